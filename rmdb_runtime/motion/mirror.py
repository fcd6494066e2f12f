"""Left-right mirroring of a trajectory (thesis 3.4.3: a one-hand gesture is stored once and
played with either hand, the one on the target's side).

The description's right-side arm axes are mirrored, so a positive value means the same motion
on either side: arm channels only swap names. Midline yaw and roll channels (neck, torso, the
eyes' yaw) flip about their neutral value; the eyes also swap, so convergence is kept.
"""

from __future__ import annotations

import numpy as np

from .keyframes import MIRROR_NEGATE, mirror_name


def mirror_channel(name: str) -> str:
    if name in ("eye_yaw_l", "eye_yaw_r"):
        return "eye_yaw_r" if name.endswith("_l") else "eye_yaw_l"
    return mirror_name(name)


def mirror(robot, channels: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(channels (D,), frames (..., D)) -> the same motion on the other side."""
    names = [robot.channels[int(c)].name for c in channels]
    out_ch = np.array(robot.indices([mirror_channel(n) for n in names]), dtype=np.int64)
    out = np.array(frames, dtype=float, copy=True)
    for j, n in enumerate(names):
        if n in MIRROR_NEGATE:
            n0, n1 = robot.neutral[int(channels[j])], robot.neutral[int(out_ch[j])]
            out[..., j] = n1 - (out[..., j] - n0)
    return out_ch, out
