"""The driver protocol every backend implements (python-can's BusABC is the model).

    open()            connect; a backend that cannot connect raises DriverError
    close()           disconnect; idempotent
    write(frame)      send one 42-channel setpoint frame (joint units); returns True if sent
    read()            latest measured 42-channel state, or None when the hardware reports none
    safe_stop(frame)  hold the robot at `frame` (the controller's own hold where it has one)
    health()          a Health snapshot

Every frame is clamped to the description's position limits and, against every frame the
robot may be holding, to the per-tick velocity limits, here as well as in the executor: no
driver ever puts an out-of-limit value or a step on a wire. `frames_over_velocity` counts the
frames this last line of defence slowed against the newest frame the robot may hold (the
executor keeps it at zero); `frames_slowed_uncertain` those it slowed only because an older
frame may be the one held.

Which frames may the robot hold? Normally the last one that reached the wire. A write that
failed part-way (`UncertainSend`: a timed-out serial write may have put all, part or none of
its frame on the wire) adds the frame tried (`frames_uncertain` counts such writes). A link
failure adds the last `in_flight_frames` frames written: bytes still in the link's buffers
when it failed never arrive (socat killed with a backlog, an adapter pulled). The next write
known to have gone out whole leaves one candidate again. Safety argument: candidates are
frames written in a row, each within one step of the next; while they span at most two steps
per channel, the window [max - step, min + step] is not empty and a frame inside it is one
step or less from whichever one the robot holds. Where they span more (frames lost in flight
at full speed) no frame can be: the middle of the span is sent, the least worst step, and
the frames after it walk on one step at a time.

Writes are serialised by a lock, so a `StallGuard` thread can send hold frames while the tick
loop is stalled. Backends over real I/O share `ReconnectingDriver`: a failing port or bus is
reported in health, frames during the outage are dropped (a stale setpoint must never be
replayed), and the connection is retried with exponential backoff on the injected clock (at its shortest delay while the
shutdown ease waits for the link: `retry_promptly`).

Each backend declares its options as a frozen dataclass (`Options`); config's `driver.<name>`
section is parsed from it, and a plain dict given to a driver goes through the same checks.
"""

from __future__ import annotations

import enum
import logging
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DriverError
from ..schema import Invalid, coerce, setting
from ..yamlio import format_key_path

log = logging.getLogger("rmdb.driver")

DEFAULT_RATE_HZ = 30.0
VELOCITY_TOLERANCE = 1e-9  # rounding slack on the per-frame step limit, joint units


@dataclass
class Health:
    backend: str
    state: str = "closed"  # closed | ok | fault
    frames_written: int = 0
    frames_dropped: int = 0
    frames_clamped: int = 0
    errors: int = 0
    reconnects: int = 0
    frames_over_velocity: int = 0  # frames the wire-level velocity limit had to slow
    hold_frames: int = 0  # frames a StallGuard sent while the tick loop was stalled
    frames_uncertain: int = 0  # writes that failed part-way: the frame may be on the wire
    frames_slowed_uncertain: int = 0  # within a step of the newest candidate, not of all
    last_error: str | None = None
    since_s: float = 0.0  # monotonic time of the last state change

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class DriverOptions:
    """A backend without options."""


@dataclass(frozen=True)
class ReconnectOptions(DriverOptions):
    """What every backend over real I/O shares (`ReconnectingDriver`)."""

    channel_map: Path | None = setting(None, "calibration and wire layout; None: the packaged "
                                             "map (drivers/channel_map.yaml)")
    reconnect_initial_s: float = setting(0.1, "first retry delay after an I/O failure", gt=0.0)
    reconnect_max_s: float = setting(5.0, "ceiling of the doubling retry delay", gt=0.0)
    in_flight_frames: int = setting(3, "frames the link may hold unreceived when it fails: after a "
                                       "fault the robot may hold any of the last this many", min=1)


def driver_options(cls: type, options, backend: str):
    """`options` (an instance of `cls`, a dict from a test or bench, or None) as `cls`; a
    bad dict is a ConfigError naming the key, as in a config file."""
    try:
        return coerce(cls, options, ("driver", backend))
    except Invalid as exc:
        raise ConfigError(f"key '{format_key_path(exc.keys)}': {exc.message}") from None


class WriteOutcome(enum.IntEnum):
    """What a backend's `_write` did with a frame (DROPPED and SENT compare equal to a bool)."""

    DROPPED = 0    # nothing of it is on the wire
    SENT = 1       # all of it was handed to the wire
    UNCERTAIN = 2  # all, part or none of it may be on the wire


class UncertainSend(Exception):
    """Raised by a backend's `_send` when the I/O failed after the frame's first byte may have
    left: the robot may hold the frame before it or this one (its cause is the I/O error)."""


class Driver(ABC):
    """Base of all backends. Subclasses implement _open, _close, _write, and optionally _read."""

    backend = "abstract"
    Options: type = DriverOptions

    def __init__(self, robot, options=None, clock=None, rate_hz: float = DEFAULT_RATE_HZ):
        self.robot = robot
        self.options = driver_options(self.Options, options, self.backend)
        self.clock = clock
        self._lower = robot.lower
        self._upper = robot.upper
        self._max_step = robot.velocity_limit / float(rate_hz)  # per frame at the stream rate
        self._last_sent: np.ndarray | None = None  # the newest frame the robot may hold
        # per channel, the least and greatest value over every frame the robot may hold
        self._held_low: np.ndarray | None = None
        self._held_high: np.ndarray | None = None
        self._slowed_for_older = False  # set by _limit_step, counted once the frame left
        self._io_lock = threading.RLock()  # the tick loop and a StallGuard thread both write
        self._health = Health(self.backend, since_s=time.monotonic())

    # ---- public protocol ---------------------------------------------------------------------
    def open(self) -> None:
        self._open()
        self._set_state("ok")

    def close(self) -> None:
        if self._health.state != "closed":
            try:
                self._close()
            finally:
                self._set_state("closed")

    def write(self, frame: np.ndarray) -> bool:
        with self._io_lock:
            self._slowed_for_older = False
            frame = self._limit_step(self._clamp(frame))
            if self._health.state == "closed":
                raise DriverError(f"{self.backend} driver: write on a closed driver")
            outcome = self._write(frame)
            if outcome != WriteOutcome.DROPPED and self._slowed_for_older:
                self._health.frames_slowed_uncertain += 1
            if outcome == WriteOutcome.SENT:
                self._health.frames_written += 1
                self._last_sent = frame
                self._held_low = self._held_high = frame
            elif outcome == WriteOutcome.UNCERTAIN:
                self._health.frames_uncertain += 1
                self._health.frames_dropped += 1
                self._last_sent = frame
                self._may_hold(frame)
            else:
                self._health.frames_dropped += 1
            return outcome == WriteOutcome.SENT

    def hold(self) -> bool:
        """Send the last frame the robot received once more (a StallGuard's keep-alive while
        the tick loop is stalled); False when there is none or it could not be sent."""
        with self._io_lock:
            if self._last_sent is None or self._health.state == "closed":
                return False
            sent = self.write(self._last_sent)
            if sent:
                self._health.hold_frames += 1
            return sent

    def last_sent(self) -> np.ndarray | None:
        """The newest frame the robot may hold: the last that reached the wire, or one whose
        write failed part-way (what a controller without feedback holds)."""
        with self._io_lock:
            return None if self._last_sent is None else self._last_sent.copy()

    def read(self) -> np.ndarray | None:
        return None

    def warm_up(self) -> None:
        """Compile or prime whatever the first write would otherwise pay for (before ticking)."""

    def retry_promptly(self, promptly: bool) -> None:
        """While True something waits on a lost link (the shutdown ease): retry it at the
        shortest delay instead of backing off. A driver without a link to retry ignores it."""

    def safe_stop(self, frame: np.ndarray) -> None:
        """Hold at `frame`. The default streams it once more; buses with a hold command use it."""
        with self._io_lock:
            if self._health.state != "closed":
                self.write(frame)

    def health(self) -> Health:
        """A snapshot (a shallow copy: every field is an immutable value; the state stream
        reads it 30 times a second, where asdict()'s deep copy cost a quarter millisecond)."""
        return replace(self._health)

    @property
    def state(self) -> str:
        """closed | ok | fault, without copying the whole Health (read every tick)."""
        return self._health.state

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- for subclasses ----------------------------------------------------------------------
    @abstractmethod
    def _open(self) -> None: ...

    @abstractmethod
    def _close(self) -> None: ...

    @abstractmethod
    def _write(self, frame: np.ndarray) -> WriteOutcome | bool:
        """Send one clamped frame: SENT (True), DROPPED (False: backend down) or UNCERTAIN."""

    def _may_hold(self, frame: np.ndarray) -> None:
        """Add `frame` to the frames the robot may hold (widen the per-channel bounds)."""
        if self._held_low is None:
            self._held_low = self._held_high = frame
        else:
            self._held_low = np.minimum(self._held_low, frame)
            self._held_high = np.maximum(self._held_high, frame)

    def _clamp(self, frame: np.ndarray) -> np.ndarray:
        frame = np.asarray(frame, dtype=float)
        if frame.shape != self._lower.shape:
            raise DriverError(f"{self.backend} driver: frame has shape {frame.shape}, "
                              f"expected ({self._lower.size},)")
        if not np.all(np.isfinite(frame)):
            raise DriverError(f"{self.backend} driver: frame contains NaN or inf")
        clamped = np.clip(frame, self._lower, self._upper)
        if not np.array_equal(clamped, frame):
            self._health.frames_clamped += 1
        return clamped

    def _limit_step(self, frame: np.ndarray) -> np.ndarray:
        """Per-frame velocity limit against every frame the robot may hold (after a
        reconnection too: a controller that lost its link holds the last frame it got)."""
        if self._held_low is None:
            return frame
        low, high = self._held_high - self._max_step, self._held_low + self._max_step
        wide = low > high  # candidates more than two steps apart: the middle is nearest all
        if np.any(wide):
            middle = (self._held_low + self._held_high) / 2.0
            low, high = np.where(wide, middle, low), np.where(wide, middle, high)
        if np.all(frame >= low - VELOCITY_TOLERANCE) and np.all(frame <= high + VELOCITY_TOLERANCE):
            return frame
        if np.all(np.abs(frame - self._last_sent) <= self._max_step + VELOCITY_TOLERANCE):
            self._slowed_for_older = True  # a step only from an older candidate
        else:
            self._health.frames_over_velocity += 1
        return np.clip(np.clip(frame, low, high), self._lower, self._upper)

    def _set_state(self, state: str, error: str | None = None) -> None:
        if error is not None:
            self._health.last_error = error
            self._health.errors += 1
        if state != self._health.state:
            self._health.state = state
            self._health.since_s = time.monotonic()


class ReconnectingDriver(Driver):
    """A driver over real I/O that survives the port or bus going away (`ReconnectOptions`).
    Retry times are on the injected clock when there is one (simulated time backs off in
    simulated seconds), else on time.monotonic."""

    Options = ReconnectOptions

    def __init__(self, robot, options=None, clock=None, rate_hz: float = DEFAULT_RATE_HZ):
        super().__init__(robot, options, clock, rate_hz)
        self._backoff_initial_s = self.options.reconnect_initial_s
        self._backoff_max_s = self.options.reconnect_max_s
        self._backoff_s = self._backoff_initial_s
        self._next_attempt_s = 0.0
        self._prompt = False  # retry_promptly: every reconnect_initial_s, no doubling
        self._connected = False
        self._recent: deque[np.ndarray] = deque(maxlen=self.options.in_flight_frames)

    @abstractmethod
    def _connect(self) -> None:
        """Open the underlying port or bus; raise on failure."""

    @abstractmethod
    def _disconnect(self) -> None:
        """Release the underlying port or bus; must not raise."""

    @abstractmethod
    def _send(self, frame: np.ndarray) -> None:
        """Put one clamped frame on the wire; raise on I/O failure: UncertainSend (from the
        I/O error) when some or all of the frame may have left, anything else when none did."""

    def _send_hold(self) -> None:
        """Put the controller's own hold command on the wire; raise on I/O failure. The
        default sends nothing more than the held frame itself."""

    def safe_stop(self, frame: np.ndarray) -> None:
        """The held frame once more, then the controller's hold command (`_send_hold`)."""
        with self._io_lock:
            self.write(frame)
            if self._connected:
                try:
                    self._send_hold()
                except Exception as exc:  # noqa: BLE001 - report, the hold frame went out
                    self._fault(exc)

    def retry_promptly(self, promptly: bool) -> None:
        """While the shutdown ease waits for the link (`shutdown_link_wait_s`) it is retried
        every `reconnect_initial_s`: the doubling delay (0.4, 0.8, 1.6, 3.2 s) put the first
        retry after a link back 3 s into a 5 s wait past the wait's end, and the ease was
        abandoned with the link up. Failed retries then log at debug (ten a second)."""
        with self._io_lock:
            if promptly == self._prompt:
                return
            self._prompt = promptly
            if promptly:
                log.info("%s driver: retrying the link every %.2f s while the ease waits",
                         self.backend, self._backoff_initial_s)
                self._backoff_s = self._backoff_initial_s
                self._next_attempt_s = min(self._next_attempt_s,
                                           self._now_s() + self._backoff_initial_s)

    def _open(self) -> None:
        try:
            self._connect()
        except Exception as exc:  # noqa: BLE001 - any backend failure is a DriverError
            raise DriverError(f"{self.backend} driver: cannot open: {exc}") from exc
        self._connected = True

    def _close(self) -> None:
        if self._connected:
            self._disconnect()
        self._connected = False

    def _write(self, frame: np.ndarray) -> WriteOutcome:
        if not self._connected and not self._try_reconnect():
            return WriteOutcome.DROPPED
        try:
            self._send(frame)
        except UncertainSend as exc:  # report, retry later; the robot may hold either frame
            self._fault(exc.__cause__ or exc)
            return WriteOutcome.UNCERTAIN
        except Exception as exc:  # noqa: BLE001 - report, drop, retry later
            self._fault(exc)
            return WriteOutcome.DROPPED
        self._recent.append(frame)
        return WriteOutcome.SENT

    def _fault(self, exc: Exception) -> None:
        """A failed link: frames written just before may still have been in its buffers, so
        the robot may hold any of the last `in_flight_frames` (`_may_hold`)."""
        for frame in self._recent:
            self._may_hold(frame)
        quiet = self._prompt and self._health.state == "fault"  # one more prompt retry failed
        log.log(logging.DEBUG if quiet else logging.WARNING,
                "%s driver: I/O failed (%s); retrying in %.2f s", self.backend, exc, self._backoff_s)
        self._set_state("fault", f"{type(exc).__name__}: {exc}")
        self._disconnect()
        self._connected = False
        self._next_attempt_s = self._now_s() + self._backoff_s
        if not self._prompt:
            self._backoff_s = min(self._backoff_s * 2.0, self._backoff_max_s)

    def _now_s(self) -> float:
        return self.clock.now() if self.clock is not None else time.monotonic()

    def _try_reconnect(self) -> bool:
        if self._now_s() < self._next_attempt_s:
            return False
        try:
            self._connect()
        except Exception as exc:  # noqa: BLE001
            self._fault(exc)
            return False
        self._connected = True
        self._health.reconnects += 1
        self._backoff_s = self._backoff_initial_s
        self._set_state("ok")
        log.info("%s driver: reconnected", self.backend)
        return True
