import pytest

from rmdb_runtime.config import DEFAULT_CONFIG, load_config
from rmdb_runtime.errors import ConfigError

from conftest import write_config


def test_shipped_config_runs_the_mock_driver():
    cfg = load_config(DEFAULT_CONFIG)
    assert cfg.driver_name == "mock" and cfg.executor.rate_hz == 30.0
    assert cfg.robot_description.is_file() and cfg.gestures_directory.is_dir()
    assert cfg.control.socket_path.is_absolute()


def test_driver_override(tmp_path):
    assert load_config(write_config(tmp_path), driver="serial").driver_name == "serial"


def _bad(tmp_path, text):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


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
])
def test_bad_config_names_file_line_and_key(tmp_path, text, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config(_bad(tmp_path, text))


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "nope.yaml")
