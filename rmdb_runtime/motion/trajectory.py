"""A trajectory: positions over time for a subset of the robot's channels, at a fixed rate."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Trajectory:
    """positions is (T, D) over `channels` (indices into the 42-channel frame), at rate_hz.

    hold_end: keep commanding the last frame after the end (gaze, expressions) instead of
    handing the channels back.
    key_frames: indices of the gesture's key poses (thesis 3.5.3).
    approach_s: when > 0, the executor first moves from wherever the channels are to frame 0
    (gaze targets, held expressions), since the synthesiser cannot know the current pose.
    """

    name: str
    channels: np.ndarray
    positions: np.ndarray
    rate_hz: float
    params: dict = field(default_factory=dict)
    key_frames: tuple[int, ...] = ()
    hold_end: bool = False
    approach_s: float = 0.0  # > 0: reach frame 0 from the current pose with a min-jerk approach

    def __post_init__(self):
        self.channels = np.asarray(self.channels, dtype=np.int64)
        self.positions = np.asarray(self.positions, dtype=float)
        if self.positions.ndim != 2 or self.positions.shape[1] != self.channels.size:
            raise ValueError(f"trajectory {self.name!r}: positions {self.positions.shape} do not "
                             f"match {self.channels.size} channels")
        if self.positions.shape[0] < 1:
            raise ValueError(f"trajectory {self.name!r}: no frames")
        if not np.all(np.isfinite(self.positions)):
            raise ValueError(f"trajectory {self.name!r}: NaN or inf in positions")

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def duration_s(self) -> float:
        return (self.n_frames - 1) / self.rate_hz

    def resampled(self, rate_hz: float) -> "Trajectory":
        """The same motion at another rate (linear interpolation; key frames moved along)."""
        if abs(rate_hz - self.rate_hz) < 1e-9:
            return self
        t_old = np.arange(self.n_frames) / self.rate_hz
        n_new = max(1, int(round(self.duration_s * rate_hz)) + 1)
        t_new = np.arange(n_new) / rate_hz
        pos = np.stack([np.interp(t_new, t_old, self.positions[:, j])
                        for j in range(self.channels.size)], axis=1)
        keys = tuple(int(round(k * rate_hz / self.rate_hz)) for k in self.key_frames)
        return Trajectory(self.name, self.channels, pos, rate_hz, dict(self.params), keys,
                          self.hold_end, self.approach_s)
