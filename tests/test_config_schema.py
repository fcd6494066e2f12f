"""The config schema is declared once, in frozen dataclasses: defaults, checks, docs."""

import asyncio
import dataclasses
import time
from pathlib import Path

import pytest

from rmdb_runtime.clock import VirtualClock
from rmdb_runtime.paths import data_directory
from rmdb_runtime.config import (DEFAULT_CONFIG, LAYER_NAMES, SECTIONS, ExecutorConfig, SpeechConfig,
                                 TransitionSettings, load_config)
from rmdb_runtime.daemon.executor import LAYER_PARTS
from rmdb_runtime.drivers import BACKENDS, make_driver, options_class
from rmdb_runtime.errors import ConfigError
from rmdb_runtime.schema import default_of, doc_of, fields_of, is_section
from rmdb_runtime.yamlio import load_strict_yaml

from conftest import written_yaml


def _resolved(value, base: Path):
    return (base / value.expanduser()).resolve() if isinstance(value, Path) else value


def _schema():
    """(yaml key path, field) of every setting, driver options included."""
    def walk(keys, cls):
        for f, tp in fields_of(cls):
            yield keys + (f.name,), f
            if is_section(tp):   # a nested section: its own keys too
                yield from walk(keys + (f.name,), tp)

    for name, cls in SECTIONS.items():
        yield from walk((name,), cls)
    for backend in BACKENDS:
        for f, _ in fields_of(options_class(backend)):
            yield ("driver", backend, f.name), f


def test_a_config_without_settings_loads_the_dataclass_defaults(tmp_path):
    cfg = load_config(written_yaml(tmp_path, "clock: real\n"))
    assert cfg.executor == ExecutorConfig()
    assert cfg.transition == TransitionSettings().planner_config()
    for section in ("control", "kv", "rules", "speech", "gaze", "tts", "camera"):
        cls = SECTIONS[section]
        # a relative default names a shipped file: it resolves against the shipped data directory
        expected = {f.name: dataclasses.asdict(default_of(f)) if is_section(tp)
                    else _resolved(default_of(f), data_directory()) for f, tp in fields_of(cls)}
        assert dataclasses.asdict(getattr(cfg, section)) == expected, section
    assert cfg.driver_name == "mock"
    for backend in BACKENDS:
        assert cfg.driver_options[backend] == options_class(backend)()
    assert cfg.gestures_directory == data_directory() / "database" / "gestures"
    assert cfg.gesture_correction is None and cfg.log_level == "INFO"   # None: as the gesture files declare


def test_every_setting_has_a_doc_and_appears_in_the_shipped_config_yaml():
    lines = load_strict_yaml(DEFAULT_CONFIG, "config", ConfigError).lines
    for keys, f in _schema():
        assert doc_of(f), f"{'.'.join(keys)} has no doc"
        assert keys in lines, f"{'.'.join(keys)} is not in config.yaml"


def test_the_config_layer_names_are_the_executors_layers():
    assert set(LAYER_NAMES) == set(LAYER_PARTS)


def test_loaded_configs_refuse_assignment():
    cfg = load_config(DEFAULT_CONFIG)
    for obj, attr, value in [(cfg, "clock", "virtual"), (cfg.executor, "planner", "inline"),
                             (cfg.control, "socket_path", Path("/tmp/x")), (cfg.driver, "substep_s", 1.0),
                             (cfg.rules, "parametric", False)]:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, attr, value)
    variant = dataclasses.replace(cfg, executor=dataclasses.replace(cfg.executor, planner="inline"))
    assert variant.executor.planner == "inline" and cfg.executor.planner == "process"


@pytest.mark.parametrize("text, pattern", [
    ("driver:\n  serial:\n    baudrate: fast\n", r"bad.yaml:3: key 'driver.serial.baudrate': expected an integer"),
    ("driver:\n  serial:\n    write_timeout_s: 0\n", r"bad.yaml:3: key 'driver.serial.write_timeout_s': must be positive"),
    ("driver:\n  can:\n    reconnect_max_s: -1\n", r"bad.yaml:3: key 'driver.can.reconnect_max_s': must be positive"),
    ("driver:\n  can:\n    channel: [can0]\n", r"bad.yaml:3: key 'driver.can.channel': expected a string"),
    ("driver:\n  mock:\n    url: loop://\n", r"bad.yaml:3: key 'driver.mock.url': unknown key \(known: time_constant_s"),
    ("driver:\n  mock:\n    record_frames: 1.5\n", r"bad.yaml:3: key 'driver.mock.record_frames': expected an integer"),
    ("driver:\n  usb: {}\n", r"bad.yaml:2: key 'driver.usb': unknown key \(known: name, mock, can, serial\)"),
])
def test_driver_options_are_checked_per_backend_with_file_line_and_key(tmp_path, text, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config(written_yaml(tmp_path, text))


def test_a_dict_given_to_make_driver_is_checked_like_the_config(robot):
    with pytest.raises(ConfigError, match=r"key 'driver.serial.baudrate': expected an integer, got 'fast'"):
        make_driver("serial", robot, {"url": "loop://", "baudrate": "fast"})
    with pytest.raises(ConfigError, match=r"key 'driver.mock.rate_hz': unknown key"):
        make_driver("mock", robot, {"rate_hz": 30})
    d = make_driver("mock", robot, {"time_constant_s": 0.2})
    assert d.options == options_class("mock")(time_constant_s=0.2)


@pytest.mark.parametrize("text, pattern", [
    ("executor:\n  rate_hz: null\n", r"bad.yaml:2: key 'executor.rate_hz': must be set"),
    ("kv:\n  namespace: 'a:b'\n", r"bad.yaml:2: key 'kv.namespace': must be non-empty, without ':'"),
    ("logging:\n  level: loud\n", r"bad.yaml:2: key 'logging.level': must be 'DEBUG', 'INFO'"),
    ("executor:\n  planner: gpu\n", r"bad.yaml:2: key 'executor.planner': must be 'process', 'thread'"),
    ("speech:\n  vad_mode: 4\n", r"bad.yaml:2: key 'speech.vad_mode': must be 0-3"),
    ("gaze:\n  alpha: 1.5\n", r"bad.yaml:2: key 'gaze.alpha': must be within \[0, 1\]"),
    ("clock: later\n", r"bad.yaml:1: key 'clock': must be 'real' or 'virtual'"),
    ("camera:\n  tape_hsv:\n    red: [1, 2, 3, 4, 5, 300]\n", r"bad.yaml:3: key 'camera.tape_hsv.red': expected six integers"),
    ("recording:\n  rate_hz: 0\n", r"bad.yaml:2: key 'recording.rate_hz': must be at least 0.1"),
    ("recording:\n  rate_hz: 1000\n", r"bad.yaml:2: key 'recording.rate_hz': 1000 Hz is above executor.rate_hz"),
    ("recording:\n  path: 5\n", r"bad.yaml:2: key 'recording.path': expected a string \(a path\), got 5"),
    ("recording:\n  path: /nonexistent/dir/x.mcap\n",
     r"bad.yaml:2: key 'recording.path': the directory /nonexistent/dir does not exist"),
    # the recogniser's latency model (virtual clock): each key named, virtual_rtf gone
    ("speech:\n  virtual_latency:\n    base_s: -0.1\n",
     r"bad.yaml:3: key 'speech.virtual_latency.base_s': must not be negative"),
    ("speech:\n  virtual_latency:\n    per_speech_s: fast\n",
     r"bad.yaml:3: key 'speech.virtual_latency.per_speech_s': expected a number"),
    ("speech:\n  virtual_latency:\n    per_s: 0.3\n",
     r"bad.yaml:3: key 'speech.virtual_latency.per_s': unknown key \(known: base_s, per_speech_s\)"),
    ("speech:\n  virtual_latency: 0.3\n", r"bad.yaml:2: key 'speech.virtual_latency': expected a mapping"),
    ("speech:\n  virtual_rtf: 0.29\n", r"bad.yaml:2: key 'speech.virtual_rtf': unknown key"),
])
def test_bounds_and_choices_come_from_the_field_declarations(tmp_path, text, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config(written_yaml(tmp_path, text))


def test_reconnect_backoff_follows_the_injected_virtual_clock(robot):
    clock = VirtualClock()
    d = make_driver("serial", robot, {"url": "loop://", "reconnect_initial_s": 0.01}, clock=clock)
    d.open()
    assert d.write(robot.neutral)
    d.port.close()                        # the link drops under the driver
    assert not d.write(robot.neutral) and d.state == "fault"
    time.sleep(0.05)                      # wall time passes, simulated time does not
    assert not d.write(robot.neutral) and d.health().reconnects == 0
    asyncio.run(clock.advance(0.01))
    assert d.write(robot.neutral) and d.health().reconnects == 1 and d.state == "ok"
    d.close()


def test_a_partial_config_elsewhere_finds_the_shipped_files_for_what_it_leaves_out(tmp_path):
    from rmdb_runtime.paths import shipped

    cfg_path = tmp_path / "lab.yaml"
    cfg_path.write_text("control:\n  socket_path: lab.sock\n")
    cfg = load_config(cfg_path)
    assert cfg.robot_description == shipped("database/robot.yaml").resolve()
    assert cfg.rules.directory == shipped("rules").resolve()
    assert cfg.control.socket_path == (tmp_path / "lab.sock").resolve()   # written: the file's dir


def test_the_recogniser_latency_model_loads_partly_given(tmp_path):
    speech = load_config(written_yaml(tmp_path, "speech:\n  virtual_latency:\n    base_s: 0.5\n")).speech
    assert speech.virtual_latency.base_s == 0.5
    assert speech.virtual_latency.latency_s(2.0) == pytest.approx(0.5 + 2.0 * SpeechConfig().virtual_latency.per_speech_s)


def test_a_file_microphone_that_does_not_exist_is_refused_at_load(tmp_path):
    # not a speech sensor restarting forever once the daemon runs
    bad = written_yaml(tmp_path, "speech:\n  backend: whisper\n  device: file:/nonexistent/visitor.wav\n")
    with pytest.raises(ConfigError, match=r"bad.yaml:3: key 'speech.device': no such WAV file: /nonexistent/visitor.wav"):
        load_config(bad)
    typed = written_yaml(tmp_path, "speech:\n  backend: text\n  device: file:/nonexistent/visitor.wav\n", "typed.yaml")
    assert load_config(typed).speech.device == "file:/nonexistent/visitor.wav"   # text hears no audio
