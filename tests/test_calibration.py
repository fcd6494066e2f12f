import numpy as np
import pytest

from rmdb_runtime.drivers import DEFAULT_CHANNEL_MAP
from rmdb_runtime.drivers.calibration import load_channel_map
from rmdb_runtime.errors import DriverError

from conftest import random_poses


def test_raw_round_trip_within_half_a_step(robot):
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    q = random_poses(robot, 200)
    for frame in q:
        back = cmap.from_raw(cmap.to_raw(frame))
        assert np.all(np.abs(back - frame) <= cmap.resolution / 2 + 1e-12)


def test_limits_map_to_the_ends_of_the_valve_range_and_inverted_channels_flip(robot):
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    lo, hi = cmap.to_raw(robot.lower), cmap.to_raw(robot.upper)
    inverted = cmap.raw_lower > cmap.raw_upper
    assert inverted.any() and (~inverted).any()
    assert np.all(lo[~inverted] == 0) and np.all(hi[~inverted] == 255)
    assert np.all(lo[inverted] == 255) and np.all(hi[inverted] == 0)


def test_out_of_range_values_saturate(robot):
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    raw = cmap.to_raw(robot.upper + 10.0)
    assert raw.dtype == np.uint8 and set(np.unique(raw)) <= {0, 255}


def test_channel_map_missing_a_channel_is_named(tmp_path, robot):
    text = DEFAULT_CHANNEL_MAP.read_text()
    bad = tmp_path / "map.yaml"
    bad.write_text("\n".join(l for l in text.splitlines() if "elbow_r," not in l))
    with pytest.raises(DriverError, match=r"map.yaml: every channel must appear exactly once; missing \['elbow_r'\]"):
        load_channel_map(bad, robot)
