"""The mock backend: a simulation of a pneumatic robot, not a no-op.

Each channel follows its command like an air cylinder with a valve: a critically damped-ish
second-order lag (time constant and damping from config), a rate limit (the valve's flow
limit, a multiple of the description's velocity limit), and hard stops at the position limits.
Integration is explicit in fixed substeps between writes, against the runtime's clock, so
"measured" positions lag the commands as a real Actroid's do, in real or virtual time.

It records the commanded and measured streams (bounded) for tests and plots, and can save
them to an npz file at close.
"""

from __future__ import annotations

import collections
import os
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from ..atomic import atomic_open
from ..clock import MonotonicClock
from ..schema import setting

from .base import DEFAULT_RATE_HZ, Driver, DriverOptions


@dataclass(frozen=True)
class MockOptions(DriverOptions):
    """The simulated pneumatics (config `driver.mock`)."""

    time_constant_s: float = setting(0.12, "pneumatic lag of each channel", gt=0.0)
    damping_ratio: float = setting(0.9, "damping of the second-order lag", gt=0.0)
    rate_limit_scale: float = setting(1.2, "valve flow limit, times the description's velocity "
                                           "limit", gt=0.0)
    substep_s: float = setting(0.002, "physics integration step", gt=0.0)
    record_frames: int = setting(18000, "commanded/measured frames kept in memory", gt=0)
    record_path: Path | None = setting(None, "npz written atomically at close, when set")


@numba.njit(cache=True, nogil=True)
def integrate(x, v, u, lower, upper, rate_limit, tau_s, zeta, dt_s, steps):
    """Explicit substeps of x'' = (u - x)/tau^2 - 2 zeta x'/tau, rate-limited, hard stops."""
    x = x.copy()
    v = v.copy()
    k_p = 1.0 / (tau_s * tau_s)
    k_d = 2.0 * zeta / tau_s
    for _ in range(steps):
        for i in range(x.size):
            vi = v[i] + ((u[i] - x[i]) * k_p - v[i] * k_d) * dt_s
            vi = min(max(vi, -rate_limit[i]), rate_limit[i])
            xi = x[i] + vi * dt_s
            if xi < lower[i]:
                xi, vi = lower[i], 0.0
            elif xi > upper[i]:
                xi, vi = upper[i], 0.0
            x[i] = xi
            v[i] = vi
    return x, v


class MockDriver(Driver):
    backend = "mock"
    Options = MockOptions

    def __init__(self, robot, options: MockOptions | dict | None = None, clock=None,
                 rate_hz: float = DEFAULT_RATE_HZ):
        super().__init__(robot, options, clock or MonotonicClock(), rate_hz)
        options = self.options
        self.time_constant_s = options.time_constant_s
        self.damping_ratio = options.damping_ratio
        self.substep_s = options.substep_s
        self.rate_limit = robot.velocity_limit * options.rate_limit_scale
        self.record_path = options.record_path
        record_frames = options.record_frames
        self.commanded = collections.deque(maxlen=record_frames)  # (t, frame)
        self.measured = collections.deque(maxlen=record_frames)
        self.position = robot.neutral
        self.velocity = np.zeros(robot.n_channels)
        self.command = robot.neutral
        self.holding = False
        self._t = None

    # ---- physics -----------------------------------------------------------------------------
    def _advance(self, t: float) -> None:
        if self._t is None:
            self._t = t
            return
        dt_total = t - self._t
        if dt_total <= 0:
            return
        n = max(1, int(np.ceil(dt_total / self.substep_s)))
        self.position, self.velocity = integrate(
            self.position, self.velocity, self.command, self._lower, self._upper,
            self.rate_limit, self.time_constant_s, self.damping_ratio, dt_total / n, n)
        self._t = t

    # ---- protocol ----------------------------------------------------------------------------
    def _open(self) -> None:
        self._t = None
        self._advance(self.clock.now())

    def _close(self) -> None:
        if self.record_path:
            self.save_recording(self.record_path)

    def _write(self, frame: np.ndarray) -> bool:
        t = self.clock.now()
        self._advance(t)
        self.command = frame.copy()
        self.holding = False
        self.commanded.append((t, self.command))
        self.measured.append((t, self.position.copy()))
        return True

    def warm_up(self) -> None:
        integrate(self.position, self.velocity, self.command, self._lower, self._upper,
                  self.rate_limit, self.time_constant_s, self.damping_ratio, 0.0, 1)

    def read(self) -> np.ndarray:
        self._advance(self.clock.now())
        return self.position.copy()

    def safe_stop(self, frame: np.ndarray) -> None:
        self.write(frame)
        self.holding = True

    # ---- recording ---------------------------------------------------------------------------
    def recording(self) -> dict[str, np.ndarray]:
        t = np.array([t for t, _ in self.commanded])
        return {
            "t_s": t,
            "commanded": np.array([f for _, f in self.commanded]).reshape(len(t), -1),
            "measured": np.array([f for _, f in self.measured]).reshape(len(t), -1),
            "channels": np.array(self.robot.channel_names),
        }

    def save_recording(self, path: str | os.PathLike) -> Path:
        """Write the recording as npz, atomically (temp file + rename)."""
        with atomic_open(path, "wb") as fh:
            np.savez(fh, **self.recording())
        return Path(path)
