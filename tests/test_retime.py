"""A too-fast step is slowed where it is, not the whole gesture (motion/retime.py)."""

import numpy as np

from conftest import REPO
from rmdb_runtime.motion.retime import limit_speed
from rmdb_runtime.motiondb.library import GestureLibrary

RATE_HZ = 30.0
LIMIT_RAD_S = np.array([3.0, 3.0])
MARGIN = 0.95


def _slow_ramp(n: int) -> np.ndarray:
    return np.stack([np.linspace(0.0, 0.5, n), np.linspace(0.0, -0.2, n)], axis=1)


def _peak_share(frames: np.ndarray) -> float:
    return float((np.abs(np.diff(frames, axis=0)) * RATE_HZ / LIMIT_RAD_S).max())


def test_a_motion_within_the_limits_is_returned_unchanged():
    frames = _slow_ramp(40)
    out, key = limit_speed(frames, 10, RATE_HZ, LIMIT_RAD_S, MARGIN)
    assert out is frames and key == 10


def test_one_fast_step_takes_the_periods_it_needs_and_the_rest_keeps_its_timing():
    frames = _slow_ramp(60)
    frames[50:, 0] += 0.6                          # a 0.6 rad jump between frames 49 and 50
    out, key = limit_speed(frames, 20, RATE_HZ, LIMIT_RAD_S, MARGIN)
    assert _peak_share(out) <= MARGIN + 1e-9
    periods_needed = 0.6 * RATE_HZ / (3.0 * MARGIN)   # ~6.3 periods instead of 1
    assert len(out) - len(frames) <= int(np.ceil(periods_needed))   # only that step slowed...
    assert np.allclose(out[:50], frames[:50])          # ...what came before is untouched
    assert np.allclose(out[-10:], frames[-10:])        # ...and so is what comes after
    assert key == 20 and np.allclose(out[key], frames[20])


def test_the_key_pose_stays_on_a_frame_when_the_lead_in_is_slowed():
    frames = _slow_ramp(40)
    frames[5:, 1] -= 0.33                          # a fast step before the key pose
    out, key = limit_speed(frames, 30, RATE_HZ, LIMIT_RAD_S, MARGIN)
    assert _peak_share(out) <= MARGIN + 1e-9
    assert np.allclose(out[key], frames[30])           # the key pose itself, on a frame


def test_the_captured_bow_plays_about_as_long_as_its_examples(robot):
    # one 0.35 rad step at the end of two captured bows used to slow the whole bow 6.6x (55 s)
    lib = GestureLibrary(robot, REPO / "database" / "gestures", RATE_HZ, REPO / "database" / "motion")
    entry = lib.gestures["BOW"].entry
    traj = lib.synthesize("BOW")
    stored_s = entry.frames.shape[1] / entry.rate_hz
    assert traj.duration_s <= 1.25 * stored_s, (traj.duration_s, stored_s)
    share = np.abs(np.diff(traj.positions, axis=0)) * traj.rate_hz / robot.velocity_limit[traj.channels]
    assert share.max() <= 1.0
