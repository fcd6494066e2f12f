"""Slowing a motion only where it is too fast for the valves.

A blend of captured examples (eq. 3.10) can hold a few steps faster than the robot's
per-channel velocity limits (an example whose end was cut mid-motion, a clipped joint). The
thesis plays captured motion at its own speed and says nothing of limits; scaling the whole
gesture by its fastest step made one 0.35 rad step at the end of the captured bow play the
whole bow 6.6 times slower (55 s). Here each step keeps its own duration unless it is too
fast, and then takes as many whole frame periods as its fastest channel needs; every other
frame, the key pose (3.5.4) with them, is kept as it was.
"""

from __future__ import annotations

import numpy as np


def step_periods(frames: np.ndarray, rate_hz: float, velocity_limit: np.ndarray, margin: float) -> np.ndarray:
    """Per step between frames, how many whole frame periods it must take: 1 where every
    channel is within `margin` x its velocity limit (rad/s), as many more as the fastest
    channel needs where one is not."""
    if len(frames) < 2:
        return np.zeros(0, dtype=np.int64)
    speed_share = np.abs(np.diff(frames, axis=0)) * rate_hz / (velocity_limit * margin)
    return np.maximum(1, np.ceil(speed_share.max(axis=1) - 1e-9)).astype(np.int64)


def limit_speed(frames: np.ndarray, key_frame: int, rate_hz: float, velocity_limit: np.ndarray,
                margin: float) -> tuple[np.ndarray, int]:
    """(frames, key frame) at the same `rate_hz`, each too-fast step spread linearly over the
    whole frame periods it needs (none faster than `margin` x the limit), every other frame
    kept as it was, so the key pose stays a frame. Unchanged when nothing is too fast."""
    periods = step_periods(frames, rate_hz, velocity_limit, margin)
    if not np.any(periods > 1):
        return frames, key_frame
    t = np.concatenate([[0], np.cumsum(periods)])          # each input frame's new index
    grid = np.arange(t[-1] + 1, dtype=float)
    out = np.stack([np.interp(grid, t, frames[:, j]) for j in range(frames.shape[1])], axis=1)
    key = int(t[key_frame]) if 0 <= key_frame < len(frames) else key_frame
    return out, key
