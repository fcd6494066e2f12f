"""Blending and smooth profiles: the Motion Graph connection of thesis eq. 3.11-3.12 and the
minimum-jerk profile (Flash & Hogan, thesis 3.5.3) used for hand-backs and eases."""

from __future__ import annotations

import numpy as np


def motion_graph_alpha(m: int) -> np.ndarray:
    """alpha(k) = 2((k+1)/m)^3 - 3((k+1)/m)^2 + 1 for k = 0..m-1 (eq. 3.12): 1 -> 0."""
    x = (np.arange(m) + 1.0) / m
    return 2.0 * x**3 - 3.0 * x**2 + 1.0


def motion_graph_blend(a_frames: np.ndarray, b_frames: np.ndarray) -> np.ndarray:
    """C_k = alpha(k) A_{i+k} + (1 - alpha(k)) B_{j-m+k} (eq. 3.11) over the m given frames."""
    m = a_frames.shape[0]
    alpha = motion_graph_alpha(m)[:, None]
    return alpha * a_frames + (1.0 - alpha) * b_frames


def decaying_extrapolation(p: np.ndarray, v: np.ndarray, dt_s: float, m: int,
                           lower: np.ndarray | None = None,
                           upper: np.ndarray | None = None) -> np.ndarray:
    """m frames continuing position p with velocity v that decays linearly to zero.

    Used as the "A" continuation when the outgoing motion has no frames left (or never had
    that DOF): it keeps the commanded velocity continuous at the start of a blend. The decay
    takes m frames, or fewer where coasting that long would cross a limit (stopping distance
    v dt m_d / 2 must fit in the room left), so the continuation never needs clipping.
    """
    m_d = np.full(p.shape, float(m))
    if lower is not None and upper is not None:
        room = np.where(v > 0, upper - p, p - lower)
        speed = np.abs(v) * dt_s
        with np.errstate(divide="ignore", invalid="ignore"):
            fit = np.where(speed > 0, 2.0 * np.maximum(room, 0.0) / speed, np.inf)
        m_d = np.clip(np.minimum(m_d, fit), 1e-9, None)
    k = np.arange(1, m + 1, dtype=float)[:, None]
    kk = np.minimum(k, m_d[None])
    return p[None] + v[None] * dt_s * (kk - kk * kk / (2.0 * m_d[None]))


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress 10s^3 - 15s^4 + 6s^5 for s in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


MIN_JERK_PEAK_SPEED = 1.875  # max of d/ds of the min-jerk profile: peak speed = 1.875 * mean


def min_jerk_path(q0: np.ndarray, q1: np.ndarray, n_frames: int) -> np.ndarray:
    """(n_frames, D) from q0 (exclusive) to q1 (inclusive) with a min-jerk profile."""
    s = min_jerk(np.arange(1, n_frames + 1) / n_frames)[:, None]
    return q0[None] + s * (q1 - q0)[None]


def min_jerk_duration(q0, q1, velocity_limit, min_duration_s: float, margin: float = 1.1) -> float:
    """Shortest min-jerk duration (>= min_duration_s) whose peak speed respects the limits."""
    need = np.max(np.abs(np.asarray(q1) - np.asarray(q0)) / velocity_limit) * MIN_JERK_PEAK_SPEED
    return max(min_duration_s, float(need) * margin)
