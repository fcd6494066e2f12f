"""`repeats` on gestures from captures (BYEBYE, BYEBYE_BOTH): the captured waves re-tiled."""

import numpy as np
import pytest

from rmdb_runtime.errors import GestureError
from rmdb_runtime.motion.cycles import find_cycle_boundaries, retile
from rmdb_runtime.motiondb.gesture import VELOCITY_MARGIN, DatabaseGesture, SynthesisOptions
from rmdb_runtime.motiondb.library import GestureLibrary
from rmdb_runtime.motiondb.store import GestureEntry

from conftest import REPO

GESTURES = REPO / "database" / "gestures"
DB = REPO / "database" / "motion"
WAVES = ("BYEBYE", "BYEBYE_BOTH")
SEAM_SLACK_RAD = 0.002


@pytest.fixture(scope="module")
def lib(robot):
    return GestureLibrary(robot, GESTURES, 30.0, DB)


def _wave_period_frames(positions: np.ndarray) -> float:
    """The waving channel's period in frames, from its spectrum's peak (independent of
    the cycle finder): the channel that varies most once its slow part is taken off."""
    slow = np.array([np.convolve(np.pad(c, 30, mode="edge"), np.ones(61) / 61, "valid") for c in positions.T]).T
    fast = positions - slow
    c = fast[:, np.argmax(fast.std(axis=0))]
    spectrum = np.abs(np.fft.rfft(c - c.mean()))
    freqs = np.fft.rfftfreq(len(c))
    band = freqs > 1 / 90                 # faster than 3 s at 30 Hz
    return 1.0 / freqs[band][np.argmax(spectrum[band])]


def _largest_step(traj) -> np.ndarray:
    return np.abs(np.diff(traj.positions, axis=0)).max(axis=0)


@pytest.mark.parametrize("name", WAVES)
def test_captured_wave_with_three_repeats_is_two_cycles_longer_than_with_one(robot, lib, name):
    assert "repeats" in lib.info(name)["parameters"]            # offered by `gesture --list`
    full = lib.synthesize(name, {"repeats": 6})
    period = _wave_period_frames(full.positions)
    one, three = lib.synthesize(name, {"repeats": 1}), lib.synthesize(name, {"repeats": 3})
    extra_cycles = (three.n_frames - one.n_frames) / period
    assert 1.6 <= extra_cycles <= 2.4, (one.n_frames, three.n_frames, period)
    assert one.n_frames < three.n_frames < full.n_frames or name == "BYEBYE"


@pytest.mark.parametrize("name", WAVES)
@pytest.mark.parametrize("repeats", [1, 2, 3, 6])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_captured_wave_repeats_stay_within_limits_without_a_jump_at_the_seams(robot, lib, name, repeats, side):
    params = {"repeats": repeats, **({"side": side} if "side" in lib.info(name)["parameters"] else {})}
    traj = lib.synthesize(name, params)
    ch, p = traj.channels, traj.positions
    assert np.all(p >= robot.lower[ch] - 1e-9) and np.all(p <= robot.upper[ch] + 1e-9)
    per_tick = np.abs(np.diff(p, axis=0)) * traj.rate_hz / robot.velocity_limit[ch]
    assert per_tick.max() <= VELOCITY_MARGIN + 1e-6
    # no seam steps further than the captured motion itself ever does in one frame (give or
    # take SEAM_SLACK_RAD: a nearly still channel's share of a seam's spread offset)
    stored = lib.synthesize(name, {k: v for k, v in params.items() if k != "repeats"} | {"repeats": 6})
    assert np.all(_largest_step(traj) <= 1.05 * _largest_step(stored) + SEAM_SLACK_RAD)


def test_retile_joins_a_drifting_wave_smoothly_and_counts_its_cycles():
    rate_hz, period = 30.0, 24
    t = np.arange(40 + 7 * period + 30)
    wave = np.where((t >= 40) & (t < 40 + 7 * period), np.sin(2 * np.pi * (t - 40) / period), 0.0)
    x = np.stack([0.6 * wave + 0.0005 * t, 0.3 * np.cos(2 * np.pi * t / period) * (wave != 0)], axis=1)
    bounds = find_cycle_boundaries(x, rate_hz)
    assert bounds is not None and np.allclose(np.diff(bounds), period, atol=1)
    n = len(bounds) - 1
    source_step = np.abs(np.diff(x, axis=0)).max(axis=0)
    for repeats in (1, 2, n + 3):
        out, key = retile(x, 10, bounds, repeats)
        assert abs(len(out) - (len(x) + (repeats - n) * period)) <= 1
        assert key == 10
        assert np.all(np.abs(np.diff(out, axis=0)).max(axis=0) <= 1.05 * source_step + 1e-9)


def test_a_motion_without_waves_has_no_cycle():
    t = np.linspace(0, 1, 200)[:, None]
    raise_and_lower = np.hstack([np.sin(np.pi * t) ** 2, 0.5 * np.sin(np.pi * t)])
    assert find_cycle_boundaries(raise_and_lower, 30.0) is None


def test_captured_gesture_without_a_repeated_cycle_refuses_repeats_and_does_not_offer_them(robot, lib):
    spec = lib.keyframes["BYEBYE"]
    wave = lib._get("BYEBYE").entry
    held = wave.frames.copy()
    held[:, 40:] = held[:, 40:41]             # the arm raised and held: nothing repeats
    entry = GestureEntry("BYEBYE", wave.channels, held, wave.key_frame, wave.params, wave.param_names,
                         wave.sources, wave.rate_hz, "captures", None)
    g = DatabaseGesture(spec, entry, robot, SynthesisOptions())
    assert "repeats" not in g.parameters
    with pytest.raises(GestureError, match="BYEBYE: the captured motion has no repeated cycle"):
        g.resolve_params({"repeats": 3})
    assert "repeats" not in g.resolve_params({"repeats": 1})
    assert g.render(robot, 30.0, {"repeats": 1}).n_frames == g.render(robot, 30.0).n_frames
