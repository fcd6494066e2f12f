import pytest

from rmdb_runtime.config import DEFAULT_CONFIG, load_config
from rmdb_runtime.errors import ConfigError

from conftest import write_config, written_yaml


def test_shipped_config_runs_the_mock_driver():
    cfg = load_config(DEFAULT_CONFIG)
    assert cfg.driver_name == "mock" and cfg.executor.rate_hz == 30.0
    assert cfg.robot_description.is_file() and cfg.gestures_directory.is_dir()
    assert cfg.control.socket_path.is_absolute()


def test_driver_override(tmp_path):
    assert load_config(write_config(tmp_path), driver="serial").driver_name == "serial"


@pytest.mark.parametrize("text, pattern", [
    ("executor:\n  rate_hz: fast\n", r"bad.yaml:2: key 'executor.rate_hz': expected a number"),
    ("executor:\n  rate_hz: -30\n", r"bad.yaml:2: key 'executor.rate_hz': must be positive"),
    ("executor:\n  rat_hz: 30\n", r"bad.yaml:2: key 'executor.rat_hz': unknown key"),
    ("driver:\n  name: usb\n", r"bad.yaml:2: key 'driver.name': unknown driver 'usb'"),
    ("driver:\n  can:\n    bitrate: true\n", r"bad.yaml:3: key 'driver.can.bitrate': expected an integer"),
    ("executor:\n  interruptible: maybe\n", r"key 'executor.interruptible': expected true or false"),
    ("executor:\n  layers: [gaze, dance]\n", r"key 'executor.layers': must list distinct layers"),
    ("robots: {}\n", r"bad.yaml:1: key 'robots': unknown section"),
    ("executor: [1, 2]\n", r"key 'executor': expected a mapping"),
    ("executor:\n  rate_hz: [\n", r"bad.yaml:\d+: not valid YAML"),
    ("- just\n- a list\n", r"expected a mapping at the top level"),
    # every leaf is type-checked
    ("speech:\n  names: [{a: 1}]\n", r"bad.yaml:2: key 'speech.names\[0\]': expected a name"),
    ("speech:\n  names:\n    - Amy\n    - [Bob]\n", r"bad.yaml:4: key 'speech.names\[1\]': expected a name"),
    ("speech:\n  names: Amy\n", r"bad.yaml:2: key 'speech.names': expected a list"),
    ("gestures:\n  correction: [POINT, 3]\n", r"key 'gestures.correction\[1\]': expected a gesture name"),
    ("rules:\n  locations:\n    desk: [1, 2]\n", r"bad.yaml:3: key 'rules.locations.desk': expected \[x, y, z\]"),
    ("rules:\n  locations:\n    desk: [1, .nan, 2]\n", r"bad.yaml:3: key 'rules.locations.desk': expected \[x, y, z\] in metres \(finite"),
    ("rules:\n  locations:\n    desk: {x: 1}\n", r"bad.yaml:3: key 'rules.locations.desk'"),
    ("rules:\n  locations: [1, 2, 3]\n", r"bad.yaml:2: key 'rules.locations': expected a mapping"),
    ("camera:\n  position_m: [0, .inf, 0]\n", r"bad.yaml:2: key 'camera.position_m': expected a list of 3 finite numbers"),
    ("camera:\n  tape_hsv:\n    red: [1, 2, 3, 4, 5, true]\n", r"bad.yaml:3: key 'camera.tape_hsv.red': expected six integers"),
    ("executor:\n  rate_hz: .nan\n", r"bad.yaml:2: key 'executor.rate_hz': expected a finite number"),
    ("executor:\n  layers: [gaze, gaze]\n", r"key 'executor.layers': must list distinct layers"),
    ("control:\n  idle_timeout_s: 0\n", r"bad.yaml:2: key 'control.idle_timeout_s': must be positive"),
])
def test_bad_config_names_file_line_and_key(tmp_path, text, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config(written_yaml(tmp_path, text))


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "nope.yaml")


def test_layers_item_that_is_a_mapping_is_a_config_error_not_a_traceback(tmp_path):
    """What hypothesis found (issue 13, item 11): it raised TypeError (unhashable dict)."""
    path = written_yaml(tmp_path, "executor:\n  layers: [gaze, {gesture: 1}, face]\n")
    with pytest.raises(ConfigError, match=r"bad.yaml:2: key 'executor.layers\[1\]': expected a layer name "
                                          r"\(a non-empty string\), got \{'gesture': 1\}"):
        load_config(path)


def test_idle_timeout_is_read_from_the_control_section(tmp_path):
    cfg = load_config(write_config(tmp_path, **{"control.idle_timeout_s": 2.5}))
    assert cfg.control.idle_timeout_s == 2.5
    assert load_config(DEFAULT_CONFIG).control.idle_timeout_s == 60.0
