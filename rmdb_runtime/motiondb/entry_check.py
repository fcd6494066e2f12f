"""Checks a motion database entry must pass before it is played (issue 13, item 6).

An entry is data from disk: a flipped byte, a NaN parameter, a rate of 0 or a frame a metre
out of range would otherwise fail at play time, in the executor's tick. Each check raises
`EntryError` with the reason; the store skips the entry and lists it (`database.py`), and the
build refuses to write an entry that fails (`db_build.py`).

The key-frame check is what the interruptible executor needs (thesis 3.5.4, Fig. 3.10): a
transition goes from the interrupted pose to the next motion's first key pose and plays on
from there, so a key pose at the end of a gesture leaves nothing of it to play (BYEBYE_BOTH's
wave at frame 398 of 399, issue 13 item 9).
"""

from __future__ import annotations

import numpy as np

from ..errors import RmdbError

RATE_HZ_RANGE = (1.0, 1000.0)       # capture rates: Kinect 30 Hz to optical mocap's few hundred
MAX_DURATION_S = 120.0              # a gesture, not a recording
MAX_EXAMPLES = 10_000
JOINT_TOLERANCE_RAD = 0.05          # retargeting clips to the limits; more than this is not ours
ABS_JOINT_LIMIT_RAD = 2 * np.pi     # without a robot description: finite and bounded
MAX_PARAM_ABS = 1e6                 # parameters are metres and radians
KEY_FRAME_MAX_SHARE = 0.6           # the first key pose within the first 60 % of the frames


class EntryError(RmdbError):
    """A database entry that cannot be played, with the reason."""


def key_frame_problem(key_frame: int, n_frames: int) -> str | None:
    """Why a key frame leaves the gesture nothing to play after a transition, or None."""
    if not 0 <= key_frame < n_frames:
        return f"key_frame {key_frame} outside the {n_frames} frames"
    last = n_frames - 1
    if last > 0 and key_frame > KEY_FRAME_MAX_SHARE * last:
        return (f"key_frame {key_frame} of {n_frames} is past {KEY_FRAME_MAX_SHARE:.0%} of the gesture: "
                f"a transition to it would skip all but {last - key_frame} frames")
    return None


def check_entry(entry, robot=None) -> None:
    """Raise EntryError unless `entry` (a GestureEntry) is consistent, finite and in range:
    shapes agree, rate and length within bounds, joint values within the robot's limits
    (JOINT_TOLERANCE_RAD), parameters finite, key frame and cycle within the frames."""
    f = entry.frames
    if f.ndim != 3 or not np.issubdtype(f.dtype, np.number):
        raise EntryError(f"frames must be a numeric (examples, frames, channels) array, got {f.dtype} {f.shape}")
    n_ex, n_fr, n_ch = f.shape
    if n_ex < 1 or n_fr < 1 or n_ch != len(entry.channels) or n_ch < 1:
        raise EntryError(f"frames {f.shape} do not match {len(entry.channels)} channels")
    if n_ex > MAX_EXAMPLES:
        raise EntryError(f"{n_ex} examples, more than {MAX_EXAMPLES}")
    rate = entry.rate_hz
    if not (np.isfinite(rate) and RATE_HZ_RANGE[0] <= rate <= RATE_HZ_RANGE[1]):
        raise EntryError(f"rate_hz {rate} outside {RATE_HZ_RANGE[0]:g}-{RATE_HZ_RANGE[1]:g} Hz")
    if n_fr / rate > MAX_DURATION_S:
        raise EntryError(f"{n_fr} frames at {rate:g} Hz is longer than {MAX_DURATION_S:g} s")
    if not np.all(np.isfinite(f)):
        raise EntryError(f"frames hold {int(np.count_nonzero(~np.isfinite(f)))} NaN or infinite values")
    _check_joints(entry, robot)
    p = entry.params
    if p.ndim != 2 or p.shape != (n_ex, len(entry.param_names)) or not np.issubdtype(p.dtype, np.number):
        raise EntryError(f"params {p.dtype} {p.shape} do not match {n_ex} examples x "
                         f"{len(entry.param_names)} parameter names")
    if not np.all(np.isfinite(p)) or (p.size and np.abs(p).max() > MAX_PARAM_ABS):
        raise EntryError("params hold NaN, infinite or absurd values")
    if len(entry.sources) != n_ex:
        raise EntryError(f"{len(entry.sources)} sources for {n_ex} examples")
    why = key_frame_problem(entry.key_frame, n_fr)
    if why:
        raise EntryError(why)
    if entry.cycle is not None:
        start, period, repeats = entry.cycle
        if start < 0 or period < 1 or repeats < 1 or start + period > n_fr:
            raise EntryError(f"cycle {entry.cycle} does not fit the {n_fr} frames")


def _check_joints(entry, robot) -> None:
    f = entry.frames
    if robot is None:
        worst = float(np.abs(f).max())
        if worst > ABS_JOINT_LIMIT_RAD:
            raise EntryError(f"a joint value of {worst:.3g} rad is beyond {ABS_JOINT_LIMIT_RAD:.3g} rad")
        return
    try:
        ch = robot.indices(entry.channels)
    except (KeyError, ValueError) as exc:
        raise EntryError(f"channels unknown to the robot description: {exc}") from None
    lo, hi = robot.lower[ch] - JOINT_TOLERANCE_RAD, robot.upper[ch] + JOINT_TOLERANCE_RAD
    over = np.maximum(lo - f, f - hi).max(axis=(0, 1))            # (D,) worst excess per channel
    if over.max() > 0:
        k = int(np.argmax(over))
        raise EntryError(f"{entry.channels[k]} goes {over[k]:.3g} rad beyond its limits "
                         f"(tolerance {JOINT_TOLERANCE_RAD} rad)")
