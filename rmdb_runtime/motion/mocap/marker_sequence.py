"""One container for every capture system: frames x markers x 3 in metres, at a known rate.

Positions are in the subject frame of DESIGN.md (x toward the subject's left, y up, z forward
out of the subject's face); untracked samples are NaN, never zeros, so they cannot become
motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class MarkerSequence:
    positions_m: np.ndarray          # (T, N, 3) float64, NaN where untracked
    rate_hz: float
    marker_names: tuple[str, ...]
    source: str = ""                 # file the capture came from
    skeleton: str = ""               # name of the skeleton mapping used
    subsets: dict = field(default_factory=dict)   # torso/arm_l/arm_r -> marker names
    end_effectors: tuple[str, ...] = ()           # one per subset, same order

    def __post_init__(self):
        p = np.asarray(self.positions_m, dtype=np.float64)
        if p.ndim != 3 or p.shape[2] != 3:
            raise ValueError(f"{self.source}: positions must be (frames, markers, 3), got {p.shape}")
        if p.shape[1] != len(self.marker_names):
            raise ValueError(f"{self.source}: {p.shape[1]} markers but {len(self.marker_names)} names")
        object.__setattr__(self, "positions_m", p)

    @property
    def n_frames(self) -> int:
        return self.positions_m.shape[0]

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.rate_hz

    def index(self, name: str) -> int:
        return self.marker_names.index(name)

    def indices(self, names) -> list[int]:
        return [self.index(n) for n in names]

    def tracked(self) -> np.ndarray:
        """(T,) bool: every marker of the frame has a finite position."""
        return np.isfinite(self.positions_m).all(axis=(1, 2))

    def with_positions(self, positions_m: np.ndarray, rate_hz: float | None = None) -> "MarkerSequence":
        return replace(self, positions_m=positions_m, rate_hz=self.rate_hz if rate_hz is None else rate_hz)

    def slice_s(self, start_s: float, end_s: float) -> "MarkerSequence":
        a = max(0, int(round(start_s * self.rate_hz)))
        b = min(self.n_frames, int(round(end_s * self.rate_hz)))
        return self.with_positions(self.positions_m[a:b])


def fill_gaps(positions_m: np.ndarray, rate_hz: float, max_gap_s: float) -> np.ndarray:
    """Linearly interpolate untracked runs no longer than `max_gap_s`; longer runs stay NaN
    (masked), as do leading and trailing runs, which have nothing to interpolate from."""
    p = positions_m.copy()
    t_count = p.shape[0]
    bad = ~np.isfinite(p).all(axis=(1, 2))
    if not bad.any() or bad.all():
        return p
    max_gap = int(round(max_gap_s * rate_hz))
    idx = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(np.int8), [0]])))
    for start, stop in zip(idx[::2], idx[1::2]):
        if start == 0 or stop == t_count or stop - start > max_gap:
            continue
        w = (np.arange(start, stop) - (start - 1)) / (stop - (start - 1))
        p[start:stop] = p[start - 1] + w[:, None, None] * (p[stop] - p[start - 1])
    return p


def resample(positions_m: np.ndarray, rate_hz: float, target_hz: float) -> np.ndarray:
    """Linear resampling in time; a NaN sample poisons only the output samples it touches."""
    if abs(rate_hz - target_hz) < 1e-9 or positions_m.shape[0] < 2:
        return positions_m
    t_count = positions_m.shape[0]
    duration_s = (t_count - 1) / rate_hz
    n_out = int(np.floor(duration_s * target_hz + 1e-9)) + 1
    x = np.arange(n_out) * (rate_hz / target_hz)
    i0 = np.minimum(np.floor(x).astype(np.int64), t_count - 2)
    w = (x - i0)[:, None, None]
    return (1.0 - w) * positions_m[i0] + w * positions_m[i0 + 1]


def resample_timestamps(times_s: np.ndarray, positions_m: np.ndarray, target_hz: float,
                        max_gap_s: float) -> np.ndarray:
    """Resample irregularly time-stamped frames (Kinect) onto a uniform grid from the first
    stamp; output samples inside a gap longer than `max_gap_s` are NaN."""
    t = times_s - times_s[0]
    n_out = int(np.floor(t[-1] * target_hz + 1e-9)) + 1
    grid = np.arange(n_out) / target_hz
    j = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 2)
    span = t[j + 1] - t[j]
    w = np.where(span > 0, (grid - t[j]) / np.where(span > 0, span, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0)[:, None, None]
    out = (1.0 - w) * positions_m[j] + w * positions_m[j + 1]
    out[(span > max_gap_s)] = np.nan
    return out
