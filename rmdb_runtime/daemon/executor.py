"""The 30 Hz interruptible gesture executor: the only writer to the driver (thesis 3.5, 5.2).

Every tick (absolute deadlines start + k/rate on the runtime's clock, never sleep(1/rate)):
compose the layers over the base pose, clamp to position and velocity limits, write the frame.

Layers (low to high priority where their masks overlap, order from config):
    gaze     neck and eyes
    gesture  body: neck, torso, arms, hands
    face     expression and mouth
A layer plays one track at a time. Playing on a busy layer interrupts it: the gesture layer
hands over through the transition planner of thesis 3.5.4 (blend, quintic or RRT, planned off
the loop), the other layers with the Motion Graph blend of eq. 3.11-3.12 over m frames from
the current commanded state, so position and velocity stay continuous. A layer
that lets go of a channel hands it back to the layers below over `handback_s`.

A tick later than one period counts as missed; the schedule re-anchors at the late tick
instead of bursting to catch up, and tracks advance one frame per tick (a stall slows the
motion down, it never jumps). Nothing heavy runs here: per-tick work is a few small numpy
operations on 42-vectors.
"""

from __future__ import annotations

import asyncio
import logging
import time

import numpy as np

from ..drivers.stall_guard import StallGuard

from ..clock import Clock
from ..config import ExecutorConfig
from ..errors import DriverFaultError, GestureError, HoldError
from ..motion.blend import (decaying_extrapolation, min_jerk, min_jerk_duration,
                           min_jerk_path, motion_graph_alpha, motion_graph_blend)
from ..motion.planning.transition import lead_frames
from ..motion.trajectory import Trajectory
from .planners import Planner, TransitionRequest

log = logging.getLogger("rmdb.executor")

LAYER_PARTS = {
    "gaze": ("neck",),
    "gesture": ("neck", "torso", "arm_l", "arm_r", "hand_l", "hand_r"),
    "face": ("face",),
}
GAZE_FACE_CHANNELS = ("eye_yaw_l", "eye_yaw_r", "eye_pitch")  # eyes belong to gaze, not face


class PlayHandle:
    """What play() returns: await it (or .wait()) for the outcome; .cancel() lets go smoothly.

    Outcomes: "completed", "interrupted" (a newer track replaced it), "cancelled", "stopped".
    """

    def __init__(self, executor: "Executor", trajectory: Trajectory, layer: str):
        self._executor = executor
        self.trajectory = trajectory
        self.layer = layer
        self.started_tick: int | None = None
        self.blend_frames = 0  # length of the eq. 3.11 hand-over actually used
        self.first_frame_s: float | None = None  # clock time of its first commanded frame
        self.transition: str | None = None  # how it was entered: blend | direct | rrt
        self._request_tick = 0  # tick of the (last) plan request
        self._asked_tick, self._asked_s = 0, 0.0  # tick and clock time of the play() call
        loop = asyncio.get_running_loop()
        self._future = loop.create_future()
        self._first_frame = loop.create_future()

    @property
    def name(self) -> str:
        return self.trajectory.name

    def done(self) -> bool:
        return self._future.done()

    @property
    def outcome(self) -> str | None:
        return self._future.result() if self._future.done() else None

    def _finish(self, outcome: str) -> None:
        if not self._future.done():
            self._future.set_result(outcome)
        if not self._first_frame.done():  # never started: wake whoever waits for the start
            self._first_frame.set_result(None)

    def _started(self, t: float) -> None:
        if self.first_frame_s is None:
            self.first_frame_s = t
            if not self._first_frame.done():
                self._first_frame.set_result(t)

    async def wait_started(self) -> float | None:
        """Clock time of the first frame of this track (None if it ended without starting)."""
        return await asyncio.shield(self._first_frame)

    def cancel(self) -> None:
        self._executor._cancel(self)

    async def wait(self) -> str:
        return await asyncio.shield(self._future)

    def __await__(self):
        return self.wait().__await__()


class _Track:
    def __init__(self, handle: PlayHandle, channels: np.ndarray, frames: np.ndarray, hold_end: bool,
                 lead: bool = False):
        self.handle = handle
        self.channels = channels
        self.frames = frames
        self.cursor = 0
        self.hold_end = hold_end
        # a lead track: the checked first frame of a transition still being planned, then the
        # stop it eases into if the plan is late; its end completes nothing
        self.lead = lead

    @property
    def finished(self) -> bool:
        return self.cursor >= self.frames.shape[0]

    def upcoming(self, m: int) -> np.ndarray | None:
        """The next m frames, or None when fewer remain."""
        if self.cursor + m > self.frames.shape[0]:
            return None
        return self.frames[self.cursor:self.cursor + m]


class _Release:
    """Channels handed back: blend from their continuation to whatever lies below (eq. 3.12)."""

    def __init__(self, channels, p, v, dt_s, n_frames, lower, upper):
        self.channels = channels
        self.a = decaying_extrapolation(p, v, dt_s, n_frames, lower[channels], upper[channels])
        self.alpha = motion_graph_alpha(n_frames)
        self.k = 0

    @property
    def finished(self) -> bool:
        return self.k >= self.alpha.size


class _Layer:
    def __init__(self, name: str, mask: np.ndarray):
        self.name = name
        self.mask = mask
        self.track: _Track | None = None
        self.releases: list[_Release] = []
        self.queue: list[tuple[PlayHandle, Trajectory]] = []
        self.pending: "_Pending | None" = None
        self.next: tuple[PlayHandle, Trajectory] | None = None  # asked for while a plan was in flight


class _Pending:
    """A transition being planned off the loop, to start at `apply_tick`."""

    def __init__(self, handle, traj, channels, b_frames, future, apply_tick):
        self.handle = handle
        self.traj = traj
        self.channels = channels
        self.b_frames = b_frames
        self.future = future
        self.apply_tick = apply_tick
        self.stopping = False  # the budget ran out: easing to a stop, then re-planning
        self.lead_frames = 0   # frames of this transition sent before its plan (the lead)


class TickStats:
    """Per-tick lateness and computation time (ring buffers) and event counters."""

    def __init__(self, window: int):
        self.lateness_s = np.zeros(window)
        self.compute_s = np.zeros(window)
        self.n = 0
        self.missed = 0
        self.clamped_ticks = 0
        self.clamp_position = 0
        self.clamp_velocity = 0
        self.write_failures = 0
        self.transitions: dict[str, int] = {}
        self.planning_s: list[float] = []  # last few thousand, for percentiles
        self.plans_late = 0
        self.plans_failed = 0
        self.request_to_start_ticks: list[int] = []   # request to the plan taking over
        self.first_setpoint_ticks: list[int] = []     # request to the new motion's first frame
        self.first_setpoint_ms: list[float] = []      # (the tick after the request: 1)
        self.leads = 0            # transitions begun with a checked lead frame
        self.leads_refused = 0    # lead frames that failed the check (planned ahead instead)

    def record(self, lateness_s: float, compute_s: float) -> None:
        i = self.n % self.lateness_s.size
        self.lateness_s[i] = lateness_s
        self.compute_s[i] = compute_s
        self.n += 1

    def summary(self) -> dict:
        m = min(self.n, self.lateness_s.size)
        late, comp = self.lateness_s[:m], self.compute_s[:m]

        def pct(a, q):
            return float(np.percentile(a, q) * 1e3) if m else 0.0

        return {
            "ticks": self.n, "missed": self.missed, "window": int(m),
            "lateness_ms": {"p50": pct(late, 50), "p99": pct(late, 99), "max": pct(late, 100)},
            "compute_ms": {"p50": pct(comp, 50), "p99": pct(comp, 99), "max": pct(comp, 100)},
            "clamped_ticks": self.clamped_ticks, "clamp_position": self.clamp_position,
            "clamp_velocity": self.clamp_velocity, "write_failures": self.write_failures,
            "transitions": dict(self.transitions), "plans_late": self.plans_late,
            "plans_failed": self.plans_failed,
            "planning_ms": {"p50": _pct(self.planning_s, 50), "p95": _pct(self.planning_s, 95),
                            "p99": _pct(self.planning_s, 99), "max": _pct(self.planning_s, 100)},
            "interrupt_to_first_setpoint": self.first_setpoint_summary(),
            "leads": self.leads, "leads_refused": self.leads_refused,
        }

    def first_setpoint_summary(self) -> dict:
        t = np.asarray(self.first_setpoint_ticks, dtype=float)
        ms = np.asarray(self.first_setpoint_ms)

        def q(a, p):
            return float(np.percentile(a, p)) if a.size else 0.0

        return {"n": int(t.size), "ticks": {"p50": q(t, 50), "p99": q(t, 99), "max": q(t, 100)},
                "ms": {"p50": q(ms, 50), "p99": q(ms, 99), "max": q(ms, 100)}}

    def record_first_setpoint(self, ticks: int, ms: float) -> None:
        self.first_setpoint_ticks = (self.first_setpoint_ticks + [ticks])[-5000:]
        self.first_setpoint_ms = (self.first_setpoint_ms + [ms])[-5000:]

    def record_plan(self, method: str, seconds: float) -> None:
        self.transitions[method] = self.transitions.get(method, 0) + 1
        self.planning_s = (self.planning_s + [seconds])[-5000:]


def _pct(values, q) -> float:
    return float(np.percentile(np.asarray(values) * 1e3, q)) if len(values) else 0.0


class Executor:
    def __init__(self, robot, driver, clock: Clock, config: ExecutorConfig | None = None,
                 planner: Planner | None = None):
        """planner: where the gesture layer's transitions are planned (thesis 3.5.4; see
        planners.py); without one, interrupts hand over with the eq. 3.11 blend only."""
        self.robot = robot
        self.planner = planner
        self.driver = driver
        self.clock = clock
        self.config = config or ExecutorConfig()
        self.period_s = 1.0 / self.config.rate_hz
        self.lower, self.upper = robot.lower, robot.upper
        self.max_step = robot.velocity_limit * self.period_s
        self.neutral = robot.neutral
        self.position = robot.neutral  # last commanded frame
        self.velocity = np.zeros(robot.n_channels)
        self.stats = TickStats(self.config.stats_window_ticks)
        self.tick_index = 0
        self.holding = False
        self.hold_reason: str | None = None
        self.hold_sticky = False  # only an operator's play(resume=True) or resume() lifts it
        self.operator_hold: str | None = None   # an operator's stop in force: said first in hold_reason
        self._base_from = self.neutral.copy()
        self._base_path: np.ndarray | None = None  # frames easing the base pose
        self._base_k = 0
        self._base_done: asyncio.Future | None = None
        self._base_waiting_since_s: float | None = None  # the base ease waits for the link
        self._last_clamp_log = -np.inf
        self._driver_state = None
        self.reconnections = 0  # driver faults recovered: each resumed from the robot's state
        # a hold frame from a thread when ticks stop (real clock only: virtual time may
        # legitimately stand still while the wall clock runs)
        self.guard = StallGuard(driver, self.period_s) if clock.realtime else None
        self._running = asyncio.Event()
        self.layers = self._make_layers()

    def close(self) -> None:
        """Stop the planning worker (the daemon calls this at shutdown)."""
        if self.planner is not None:
            self.planner.close()

    def _make_layers(self) -> dict[str, _Layer]:
        layers = {}
        eyes = np.zeros(self.robot.n_channels, bool)
        eyes[self.robot.indices(GAZE_FACE_CHANNELS)] = True
        for name in self.config.layers:
            if name not in LAYER_PARTS:
                raise ValueError(f"executor.layers: unknown layer {name!r}; use {sorted(LAYER_PARTS)}")
            mask = np.zeros(self.robot.n_channels, bool)
            mask[self.robot.part_indices(*LAYER_PARTS[name])] = True
            if name == "gaze":
                mask |= eyes
            elif name == "face":
                mask &= ~eyes
            layers[name] = _Layer(name, mask)
        return layers

    # ---- public API --------------------------------------------------------------------------
    def play(self, trajectory: Trajectory, layer: str = "gesture", resume: bool = False) -> PlayHandle:
        """Start `trajectory` on `layer` at the next tick, interrupting what plays there.

        During a sticky hold (an operator stop, a driver fault) only an operator's request
        (`resume=True`) plays; anything else (rules, gaze tracking) gets HoldError."""
        if layer not in self.layers:
            raise GestureError(f"unknown layer {layer!r}; layers are {list(self.layers)}")
        lay = self.layers[layer]
        outside = [self.robot.channels[c].name for c in trajectory.channels if not lay.mask[c]]
        if outside:
            raise GestureError(f"{trajectory.name}: channels {outside} are not in layer {layer!r}")
        if self.driver.state == "fault":
            raise DriverFaultError(f"driver fault ({self.driver.health().last_error}): holding; "
                                   f"{trajectory.name} refused until the driver reconnects")
        if self.holding and self.hold_sticky and not resume:
            raise HoldError(f"holding ({self.hold_reason}): {trajectory.name} refused until an "
                            f"operator resumes (rmdb resume, or rmdb gesture)")
        traj = trajectory.resampled(self.config.rate_hz)
        handle = PlayHandle(self, traj, layer)
        handle._asked_tick, handle._asked_s = self.tick_index, self.clock.now()
        if self.holding:
            self._resume()
        busy = (lay.track is not None and not lay.track.finished) or lay.pending is not None
        if busy and not self.config.interruptible:   # a track that only holds its end has ended
            lay.queue.append((handle, traj))
            return handle
        self._start(lay, handle, traj)
        return handle

    def _clear_layers(self, outcome: str) -> None:
        """Every layer lets go at once (no hand-back); all its handles end with `outcome`."""
        for lay in self.layers.values():
            if lay.track is not None:
                lay.track.handle._finish(outcome)
            for handle, _ in lay.queue:
                handle._finish(outcome)
            if lay.pending is not None:
                lay.pending.handle._finish(outcome)
            if lay.next is not None:
                lay.next[0]._finish(outcome)
            lay.track, lay.releases, lay.queue, lay.pending, lay.next = None, [], [], None, None

    def stop(self, reason: str = "stop command", sticky: bool = True, operator: bool = False) -> None:
        """Immediate safe hold at the current commanded pose; always accepted. A sticky hold
        (the default: operator stops, driver faults) lasts until an operator resumes. operator:
        an operator's stop, which hold_reason names first until resumed, whatever happens after
        (a driver fault and its reconnection are told after it: the hold is what the operator
        must know)."""
        if operator:
            self.operator_hold = reason
        self._clear_layers("stopped")
        self._end_base("stopped")
        self._base_from = self.position.copy()
        self.velocity[:] = 0.0
        self.holding, self.hold_reason = True, self._hold_text(reason)
        self.hold_sticky = sticky or self.hold_sticky  # a later planner hold keeps it sticky
        log.warning("safe hold: %s", reason)
        try:
            self.driver.safe_stop(self.position)
        except Exception as exc:  # noqa: BLE001 - a stop must never raise
            log.error("driver safe_stop failed: %s", exc)

    def _hold_text(self, reason: str) -> str:
        """hold_reason: an operator's stop in force first, then what happened since."""
        if self.operator_hold is None or reason == self.operator_hold:
            return reason
        return f"{self.operator_hold} (operator stop; since then: {reason})"

    def resume(self) -> bool:
        """An operator lifts the hold: the base pose eases from where the robot holds back to
        neutral. False when not holding; DriverFaultError while the driver is faulted."""
        if self.driver.state == "fault":
            raise DriverFaultError(f"driver fault ({self.driver.health().last_error}): holding "
                                   "until the driver reconnects")
        if not self.holding:
            return False
        self._resume()
        return True

    async def ease_to_neutral(self, min_duration_s: float | None = None) -> str:
        """Let go of every layer and ease the whole robot to its neutral pose (min-jerk), from
        the frame the robot last received. The ease advances only on frames that reach the
        robot: while the driver link is down it waits (ending "link down" after
        `shutdown_link_wait_s`: the robot holds its last frame), and when the link returns it
        starts again from the robot's state, so no frame of it needs clamping."""
        self._clear_layers("cancelled")
        self.holding, self.hold_reason, self.hold_sticky = False, None, False
        self.operator_hold = None
        dur = min_jerk_duration(self.position, self.neutral, self.robot.velocity_limit,
                                self.config.shutdown_ease_s if min_duration_s is None else min_duration_s)
        done = self._ease_base(self.position, self.neutral, dur)
        return await asyncio.shield(done)

    def current(self) -> dict:
        """Commanded state now: position and velocity (42-vectors) and what each layer plays."""
        return {
            "position": self.position.copy(), "velocity": self.velocity.copy(),
            "layers": {n: (lay.track.handle.name if lay.track else None)
                       for n, lay in self.layers.items()},
        }

    def layer_progress(self) -> dict:
        """Per layer what plays and how far, read-only (the state stream samples it between
        ticks): gesture, params, frame, frames, progress 0..1, transition, held, pending."""
        out = {}
        for name, lay in self.layers.items():
            tr, pend = lay.track, lay.pending
            entry = {"gesture": None, "params": None, "frame": 0, "frames": 0, "progress": None,
                     "transition": None, "held": False,
                     "pending": pend.handle.name if pend is not None else None}
            if tr is not None:
                frames = int(tr.frames.shape[0])
                frame = min(tr.cursor, frames)
                entry.update(gesture=tr.handle.name, params=dict(tr.handle.trajectory.params),
                             frame=frame, frames=frames, progress=frame / frames,
                             transition=tr.handle.transition, held=tr.finished and tr.hold_end)
            out[name] = entry
        return out

    def status(self) -> dict:
        s = self.stats.summary()
        s.update({
            "rate_hz": self.config.rate_hz, "holding": self.holding, "hold_reason": self.hold_reason,
            "hold_sticky": self.hold_sticky, "operator_hold": self.operator_hold,
            "faulted": self.driver.state == "fault", "reconnections": self.reconnections,
            "stall_guard": self.guard.status() if self.guard is not None else None,
            "interruptible": self.config.interruptible,
            "layers": {n: (lay.track.handle.name if lay.track else None) for n, lay in self.layers.items()},
        })
        return s

    # ---- the loop ----------------------------------------------------------------------------
    async def run(self) -> None:
        """Tick forever on absolute deadlines; cancel the task to end it. The stall guard
        runs beside it and holds the robot from a thread if the loop stops ticking."""
        clock, period = self.clock, self.period_s
        anchor, k = clock.now(), 0
        self._running.set()
        if self.guard is not None:
            self.guard.start()
        try:
            while True:
                deadline = anchor + k * period
                await clock.sleep_until(deadline)
                woke = clock.now()
                lateness = woke - deadline
                if lateness > period:
                    self.stats.missed += int(lateness // period)
                    anchor, k = woke, 0  # re-anchor: no burst of catch-up ticks
                c0 = time.perf_counter()
                self.tick()
                if self.guard is not None:
                    self.guard.feed()
                self.stats.record(lateness, time.perf_counter() - c0)
                k += 1
        finally:
            if self.guard is not None:
                self.guard.close()

    def tick(self) -> np.ndarray:
        """Compute, clamp and write one frame. Public so tests can single-step."""
        self._watch_driver()
        out = self._base_frame()
        for lay in self.layers.values():
            self._compose(lay, out)
        frame = self._clamp(out)
        self.velocity = (frame - self.position) / self.period_s
        self.position = frame
        self.tick_index += 1
        try:
            sent = self.driver.write(frame)
        except Exception as exc:  # noqa: BLE001 - the loop outlives any driver error
            sent = False
            log.error("driver write failed: %s", exc)
        if not sent:
            self.stats.write_failures += 1
            self._follow_robot()
        self._advance_base(sent)
        return frame

    def _follow_robot(self) -> None:
        """A frame that did not reach the robot did not move it: the commanded state stays at
        what the robot last received, so the next frame is measured from there (no step)."""
        last = self.driver.last_sent()
        if last is not None:
            self.position = last
            self.velocity = np.zeros_like(last)

    # ---- internals ---------------------------------------------------------------------------
    def _start(self, lay: _Layer, handle: PlayHandle, traj: Trajectory) -> None:
        if self.planner is not None and lay.name == "gesture" and traj.approach_s <= 0:
            if lay.pending is not None and not lay.pending.stopping:
                # latest wins, but the plan in flight still lands: requests coming faster than
                # a plan takes would otherwise replace each other and nothing would ever move
                if lay.next is not None:
                    lay.next[0]._finish("interrupted")
                lay.next = (handle, traj)
                return
            self._request_transition(lay, handle, traj)
        else:
            self._start_blend(lay, handle, traj)

    def _start_next(self, lay: _Layer) -> None:
        """Plan what was asked for while the last plan was in flight, from where we are now."""
        if lay.next is not None:
            handle, traj = lay.next
            lay.next = None
            self._request_transition(lay, handle, traj)

    def _start_blend(self, lay: _Layer, handle: PlayHandle, traj: Trajectory) -> None:
        m = min(self.config.blend_frames, traj.n_frames)
        ch, frames = traj.channels, traj.positions.copy()
        if traj.approach_s > 0:
            n = max(1, int(round(traj.approach_s * self.config.rate_hz)))
            frames = np.vstack([min_jerk_path(self.position[ch], frames[0], n), frames[1:]])
            m = min(self.config.blend_frames, frames.shape[0])
        old = lay.track
        if m > 0 and (old is not None or np.any(np.abs(frames[0] - self.position[ch]) > 1e-9)):
            m, a, frames = self._fit_blend(old, ch, frames, m)
            frames[:m] = motion_graph_blend(a, frames[:m])
        if old is not None:
            old.handle._finish("interrupted")
            gone = np.setdiff1d(old.channels, ch)
            if gone.size:
                self._release(lay, gone)
        # channels the new track takes over are no longer being handed back
        for rel in lay.releases:
            keep = ~np.isin(rel.channels, ch)
            rel.channels, rel.a = rel.channels[keep], rel.a[:, keep]
        lay.releases = [r for r in lay.releases if r.channels.size]
        handle.started_tick = self.tick_index
        handle.blend_frames = m if m > 0 else 0
        lay.track = _Track(handle, ch, frames, traj.hold_end)

    def _continuation(self, old: _Track | None, ch: np.ndarray, m: int) -> np.ndarray:
        """"A" of eq. 3.11 for channels ch: the outgoing track's next m frames, re-based on
        the commanded state, or a decaying extrapolation of the commanded velocity."""
        p, v = self.position[ch], self.velocity[ch]
        a = decaying_extrapolation(p, v, self.period_s, m, self.lower[ch], self.upper[ch])
        if old is not None and old.cursor > 0:
            nxt = old.upcoming(m)
            if nxt is not None:
                prev = old.frames[old.cursor - 1]
                cols = {c: j for j, c in enumerate(old.channels)}
                for j, c in enumerate(ch):
                    if c in cols:
                        a[:, j] = nxt[:, cols[c]] - prev[cols[c]] + p[j]
        # re-basing can push the continuation past a limit; the blend must not follow it there
        return np.clip(a, self.lower[ch], self.upper[ch])

    # ---- planned transitions (thesis 3.5.4) ---------------------------------------------------
    def _request_transition(self, lay: _Layer, handle: PlayHandle, traj: Trajectory) -> None:
        """Plan from the commanded state to B's first key pose, over B's channels plus the
        ones this layer still moves (they go to the rest pose), so the planner sees every arm
        that moves. A planner on the loop: now. One off it: from checked lead frames sent
        meanwhile (_start_with_lead), or else for the state `plan_lookahead_ticks` ahead while
        the current motion keeps playing; applied then."""
        if lay.pending is not None:
            lay.pending.handle._finish("interrupted")
            lay.pending = None
        moving = [traj.channels]
        if lay.track is not None:
            moving.append(lay.track.channels)
        moving += [r.channels for r in lay.releases]
        ch = np.unique(np.concatenate(moving))
        b = np.tile(self._base_from[ch], (traj.n_frames, 1))
        b[:, np.searchsorted(ch, traj.channels)] = traj.positions
        key = traj.key_frames[0] if traj.key_frames else 0
        if self.planner.off_loop and self._start_with_lead(lay, handle, traj, ch, b, key):
            return
        ahead = max(1, self.config.plan_lookahead_ticks) if self.planner.off_loop else 0
        p0, v0, a_next = self._predict(lay, ch, ahead)
        request = TransitionRequest(p0, v0, b, key, self.position.copy(), a_next,
                                    self.config.blend_frames, self.tick_index, ch)
        if not self.planner.off_loop:
            plan = self.planner.plan(request)
            self.stats.request_to_start_ticks.append(0)
            self._install(lay, handle, traj, ch, b, plan)
            return
        future = self.planner.submit(request)
        lay.pending = _Pending(handle, traj, ch, b, future, self.tick_index + ahead)
        handle._request_tick = self.tick_index

    def _start_with_lead(self, lay, handle, traj, ch, b, key) -> bool:
        """Send the transition's first frames from the next tick on and plan the rest from
        the last of them.

        The lead frames are the first `plan_lookahead_ticks` frames of the direct quintic
        toward B's key pose (motion.planning.transition.lead_frames), kept within the joint
        and velocity limits, and checked densely against the capsule model (each frame and
        the segment into it) before they are queued. The planner gets the state at the last
        lead frame and has the lookahead to answer, as before; its plan takes over right
        after. Behind the lead frames the lead track eases to a stop along the outgoing
        motion, so a late plan falls back as before. False (nothing changed) when there is
        no checker or the lead frames are not free."""
        if self.planner.checker is None:
            return False
        ahead = max(1, self.config.plan_lookahead_ticks)
        p, v = self.position[ch], self.velocity[ch]
        g = b[key]
        vg = (b[key] - b[key - 1]) * self.config.rate_hz if key > 0 else np.zeros_like(g)
        lead = lead_frames(p, v, g, vg, self.robot.velocity_limit[ch], self.config.rate_hz, ahead)
        prev = p
        for i in range(lead.shape[0]):   # within the limits the clamp enforces, so sent as is
            lead[i] = np.clip(lead[i], np.maximum(self.lower[ch], prev - self.max_step[ch]),
                              np.minimum(self.upper[ch], prev + self.max_step[ch]))
            prev = lead[i]
        ahead = lead.shape[0]
        full = np.tile(self.position, (ahead + 1, 1))
        full[1:, ch] = lead
        if not self.planner.frames_free(full):
            self.stats.leads_refused += 1
            return False
        old = lay.track
        n = 2 * max(1, self.config.blend_frames)
        cont = self._continuation(old, ch, n + ahead)   # what the old motion would send
        after = cont[ahead:] - cont[ahead - 1] + lead[-1]   # ... after the lead, from its end
        v_end = (lead[-1] - (lead[-2] if ahead > 1 else p)) / self.period_s
        frames = np.vstack([lead, self._stop_frames(lead[-1], after, n)])
        base = self.position.copy()
        base[ch] = lead[-1]
        request = TransitionRequest(lead[-1].copy(), v_end, b, key, base, after,
                                    self.config.blend_frames, self.tick_index, ch)
        future = self.planner.submit(request)
        if old is not None and old.handle is not handle:
            old.handle._finish("interrupted")
        self._drop_released(lay, ch)
        handle.started_tick = handle._request_tick = self.tick_index
        lay.track = _Track(handle, ch, frames, hold_end=True, lead=True)
        lay.pending = _Pending(handle, traj, ch, b, future, self.tick_index + ahead)
        lay.pending.lead_frames = ahead
        self.stats.leads += 1
        return True

    def _drop_released(self, lay: _Layer, ch: np.ndarray) -> None:
        """Channels a new track takes over are no longer being handed back."""
        for rel in lay.releases:
            keep = ~np.isin(rel.channels, ch)
            rel.channels, rel.a = rel.channels[keep], rel.a[:, keep]
        lay.releases = [r for r in lay.releases if r.channels.size]

    @staticmethod
    def _stop_frames(p: np.ndarray, cont: np.ndarray, n: int) -> np.ndarray:
        """n frames from p along cont (the motion's next frames) with the progress rate
        falling linearly to zero: an ease to a stop along an already planned path."""
        k = np.arange(1, n + 1, dtype=float)
        u = k - k * k / (2.0 * n)
        pts = np.vstack([p[None], cont[:n]])
        idx = np.arange(pts.shape[0], dtype=float)
        return np.stack([np.interp(u, idx, pts[:, j]) for j in range(p.size)], axis=1)

    def _predict(self, lay: _Layer, ch: np.ndarray, ahead: int):
        """Commanded position and velocity of `ch` `ahead` ticks from now if nothing changes,
        and the outgoing motion's frames after that (for the blend)."""
        horizon = ahead + self.config.blend_frames + 1
        cont = self._continuation(lay.track, ch, horizon)
        if ahead == 0:
            return self.position[ch].copy(), self.velocity[ch].copy(), cont
        p = cont[ahead - 1]
        prev = cont[ahead - 2] if ahead >= 2 else self.position[ch]
        return p.copy(), (p - prev) / self.period_s, cont[ahead:]

    def _install(self, lay, handle, traj, ch, b, plan, lead_frames: int = 0) -> None:
        self.stats.record_plan(plan.method, plan.planning_s)
        if lay.track is not None and lay.track.handle is not handle:
            lay.track.handle._finish("interrupted")
        if plan.method == "failed":
            self.stats.plans_failed += 1
            handle._finish("failed")
            log.error("no collision-free transition to %s found in %.0f ms; holding",
                      traj.name, plan.planning_s * 1e3)
            self.stop(f"no collision-free transition to {traj.name}", sticky=False)
            return
        frames = np.vstack([plan.frames, b[plan.key_frame:]]) if plan.key_frame < b.shape[0] \
            else plan.frames
        self._drop_released(lay, ch)  # the planned track now owns these channels
        if handle.started_tick is None:
            handle.started_tick = self.tick_index
        handle.blend_frames = plan.frames.shape[0] + lead_frames
        handle.transition = plan.method
        lay.track = _Track(handle, ch, frames, traj.hold_end)

    def _service_pending(self, lay: _Layer) -> None:
        pend = lay.pending
        if pend is None or self.tick_index < pend.apply_tick:
            return
        if pend.future.done() and not pend.stopping:
            lay.pending = None
            try:
                plan = pend.future.result()
            except Exception as exc:  # noqa: BLE001 - a planner bug must end in a hold
                log.exception("transition planner failed")
                pend.handle._finish("failed")
                self.stop(f"transition planner error: {exc}", sticky=False)
                return
            self.stats.request_to_start_ticks.append(self.tick_index - pend.handle._request_tick)
            self._install(lay, pend.handle, pend.traj, pend.channels, pend.b_frames, plan,
                          pend.lead_frames)
            self._start_next(lay)
            return
        if not pend.stopping:
            # budget exceeded: ease to a stop along the current motion (collision-free: it is
            # the motion already verified), then plan again from rest
            self.stats.plans_late += 1
            log.warning("transition plan late; easing to a stop before %s", pend.traj.name)
            pend.stopping = True
            if lay.track is not None and lay.track.lead:
                self._check_lead_stop(lay)   # the lead track already eases to a stop
            else:
                self._ease_to_stop(lay)
            return
        stopped = lay.track is None or lay.track.finished
        if pend.future.done() and stopped:
            lay.pending = None  # the held stop pose stays on the layer until the new plan lands
            if lay.next is not None:  # a newer request replaces the one that was late
                pend.handle._finish("interrupted")
                self._start_next(lay)
            else:
                self._request_transition(lay, pend.handle, pend.traj)

    def _check_lead_stop(self, lay: _Layer) -> None:
        """A late plan after a lead frame: its stop frames are sent from now on, so they are
        checked densely first (they follow the outgoing motion, re-based); if they are not
        free, hold here instead."""
        tr = lay.track
        rest = tr.frames[tr.cursor:]
        full = np.tile(self.position, (rest.shape[0] + 1, 1))
        full[1:, tr.channels] = rest
        if rest.shape[0] and not self.planner.frames_free(full):
            tr.frames = tr.frames[:max(1, tr.cursor)]   # its end: the frame last sent
            log.warning("late plan: the stop after the lead frame is not collision-free; holding")

    def _ease_to_stop(self, lay: _Layer) -> None:
        tr = lay.track
        if tr is None or tr.finished:
            return
        tr.handle._finish("interrupted")
        n = 2 * max(1, self.config.blend_frames)
        cont = self._continuation(tr, tr.channels, n)
        frames = self._stop_frames(self.position[tr.channels], cont, n)
        lay.track = _Track(tr.handle, tr.channels, frames, hold_end=True)

    def _fit_blend(self, old, ch, frames, m):
        """Choose m of eq. 3.11 so the blend respects the velocity limits.

        C'_k = alpha'(A - B) + alpha A' + (1 - alpha) B', and |alpha'| <= 1.5/m per frame, so
        m >= 1.5 |A - B| / ((v_max - max(|A'|, |B'|)) * period) keeps |C'| within v_max. A and B
        change with m, hence a few fixed-point rounds (the configured m is the minimum).
        """
        for _ in range(6):
            frames, a = self._blend_inputs(old, ch, frames, m)
            need = self._frames_needed(ch, a, frames[:m])
            if need <= m:
                return m, a, frames
            m = need
        frames, a = self._blend_inputs(old, ch, frames, m)
        return m, a, frames

    def _blend_inputs(self, old, ch, frames, m):
        if m > frames.shape[0]:  # B shorter than the blend: it holds its last frame
            frames = np.vstack([frames, np.repeat(frames[-1:], m - frames.shape[0], axis=0)])
        return frames, self._continuation(old, ch, m)

    def _frames_needed(self, ch, a: np.ndarray, b: np.ndarray) -> int:
        vmax = self.robot.velocity_limit[ch]
        gap = np.abs(a - b).max(axis=0)
        step = lambda x: np.abs(np.diff(x, axis=0, prepend=x[:1])).max(axis=0)  # noqa: E731
        v_ab = np.maximum(np.maximum(step(a), step(b)),
                          np.abs(a[0] - self.position[ch])) / self.period_s
        slack = np.maximum(vmax - v_ab, 0.25 * vmax)
        return int(np.ceil((1.5 * gap / (slack * self.period_s)).max(initial=0.0)))

    def _release_for(self, ch: np.ndarray, p: np.ndarray, v: np.ndarray) -> _Release:
        """Hand channels back to the layers below over handback_s, or longer when the base
        pose is far or the channels are moving fast (same bound as _fit_blend)."""
        n = max(1, int(round(self.config.handback_s * self.config.rate_hz)))
        for _ in range(6):
            rel = _Release(ch, p, v, self.period_s, n, self.lower, self.upper)
            below = np.broadcast_to(self._base_from[ch], rel.a.shape)
            need = self._frames_needed(ch, rel.a, below)
            if need <= n:
                break
            n = need
        return rel

    def _release(self, lay: _Layer, channels: np.ndarray) -> None:
        lay.releases.append(self._release_for(channels, self.position[channels],
                                              self.velocity[channels]))

    def _cancel(self, handle: PlayHandle) -> None:
        lay = self.layers[handle.layer]
        if lay.pending is not None and lay.pending.handle is handle:
            lay.pending = None   # its plan, when it lands, is dropped
        if lay.track is not None and lay.track.handle is handle:
            lay.track = None
            self._release(lay, handle.trajectory.channels)
            handle._finish("cancelled")
            self._next_queued(lay)
        else:
            lay.queue = [(h, t) for h, t in lay.queue if h is not handle]
            handle._finish("cancelled")

    def _next_queued(self, lay: _Layer) -> None:
        if lay.queue and lay.track is None:
            handle, traj = lay.queue.pop(0)
            self._start(lay, handle, traj)

    def _compose(self, lay: _Layer, out: np.ndarray) -> None:
        if lay.pending is not None:
            self._service_pending(lay)
        for rel in lay.releases:
            w = rel.alpha[rel.k]
            out[rel.channels] = w * rel.a[rel.k] + (1.0 - w) * out[rel.channels]
            rel.k += 1
        if lay.releases:
            lay.releases = [r for r in lay.releases if not r.finished]
        tr = lay.track
        if tr is None:
            return
        if tr.finished:  # hold_end tracks keep their last frame
            out[tr.channels] = tr.frames[-1]
            return
        out[tr.channels] = tr.frames[tr.cursor]
        if tr.cursor == 0 and tr.handle.first_frame_s is None:
            self._first_setpoint(tr.handle)
        tr.cursor += 1
        if tr.finished and tr.lead:
            return   # the stop a late plan eased into: held until the plan lands
        if tr.finished:
            tr.handle._finish("completed")
            if tr.hold_end and lay.queue:
                # a held end is an end: what waited (un-interruptible systems) starts now
                self._start(lay, *lay.queue.pop(0))
            elif not tr.hold_end:
                lay.track = None
                # hand back from the value just composed, so the blend starts where we are
                v = (tr.frames[-1] - tr.frames[-2]) * self.config.rate_hz if tr.frames.shape[0] > 1 \
                    else np.zeros(tr.channels.size)
                rel = self._release_for(tr.channels, tr.frames[-1], v)
                lay.releases.append(rel)
                self._next_queued(lay)

    def _first_setpoint(self, handle: PlayHandle) -> None:
        """The new motion's first frame goes out this tick: count the ticks since the request
        (the next tick is 1) and the clock time, and wake whoever waits for the start."""
        now = self.clock.now()
        self.stats.record_first_setpoint(self.tick_index - handle._asked_tick + 1,
                                         (now - handle._asked_s) * 1e3)
        handle._started(now)

    def _base_frame(self) -> np.ndarray:
        if self._base_path is not None:
            return self._base_path[self._base_k].copy()
        if self.holding:
            return self.position.copy()
        return self._base_from.copy()

    def _advance_base(self, sent: bool) -> None:
        """Step the base ease on after its frame reached the robot. A dropped frame did not
        move the robot (_follow_robot), so the ease waits for the link instead of running on
        ahead of it; after `shutdown_link_wait_s` without a frame through it gives up."""
        if self._base_path is None:
            return
        if not sent:
            now = self.clock.now()
            if self._base_waiting_since_s is None:
                self._wait_for_link(now)
            elif now - self._base_waiting_since_s >= self.config.shutdown_link_wait_s:
                log.error("driver link down for %.1f s: the ease is abandoned, the robot holds "
                          "its last frame", now - self._base_waiting_since_s)
                self._end_base("link down")
            return
        self._wait_for_link(None)
        self._base_k += 1
        if self._base_k >= self._base_path.shape[0]:
            self._base_from = self._base_path[-1].copy()
            self._end_base("completed")

    def _wait_for_link(self, since_s: float | None) -> None:
        """The base ease waits for the link from `since_s` (None: no longer). While it waits
        the driver retries at its shortest delay, so a link back within
        `shutdown_link_wait_s` is found in time (its doubling backoff missed it)."""
        if (since_s is None) != (self._base_waiting_since_s is None):
            self.driver.retry_promptly(since_s is not None)
        self._base_waiting_since_s = since_s

    def _end_base(self, outcome: str) -> None:
        if self._base_path is not None and outcome != "completed":
            self._base_from = self.position.copy()
        self._base_path = None
        self._wait_for_link(None)
        if self._base_done is not None and not self._base_done.done():
            self._base_done.set_result(outcome)

    def _ease_base(self, q0: np.ndarray, q1: np.ndarray, duration_s: float,
                   done: asyncio.Future | None = None) -> asyncio.Future:
        """A min-jerk base path q0 -> q1; `done` (resolved when it ends) a new future unless
        an ease re-planned from a new start keeps its own."""
        n = max(1, int(round(duration_s * self.config.rate_hz)))
        s = min_jerk(np.arange(1, n + 1) / n)[:, None]
        self._base_path = q0[None] + s * (q1 - q0)[None]
        self._base_k = 0
        self._wait_for_link(None)
        if self._base_done is not None and self._base_done is not done and not self._base_done.done():
            self._base_done.set_result("interrupted")
        self._base_done = done if done is not None else asyncio.get_running_loop().create_future()
        return self._base_done

    def _replan_base(self) -> None:
        """A base ease under way when the robot's state was adopted (reconnection): it starts
        again from that state to the same end, no faster than what was left of it."""
        if self._base_path is None:
            return
        target = self._base_path[-1].copy()
        left_s = (self._base_path.shape[0] - self._base_k) / self.config.rate_hz
        dur = min_jerk_duration(self.position, target, self.robot.velocity_limit, left_s)
        self._ease_base(self.position.copy(), target, dur, done=self._base_done)

    def _resume(self) -> None:
        """Leave a safe hold: the base pose eases from where the robot holds back to neutral."""
        self.holding, self.hold_reason, self.hold_sticky = False, None, False
        self.operator_hold = None
        dur = min_jerk_duration(self.position, self.neutral, self.robot.velocity_limit,
                                self.config.handback_s)
        self._ease_base(self.position.copy(), self.neutral, dur)

    def _clamp(self, out: np.ndarray) -> np.ndarray:
        """Position limits, then velocity limits against the last commanded frame."""
        frame = np.clip(out, self.lower, self.upper)
        pos_hits = int(np.count_nonzero(frame != out))
        step = frame - self.position
        limited = np.clip(step, -self.max_step, self.max_step)
        vel_hits = int(np.count_nonzero(limited != step))
        if pos_hits or vel_hits:
            frame = self.position + limited
            # the velocity clamp can only move toward a limit-respecting target, but be exact
            frame = np.clip(frame, self.lower, self.upper)
            self.stats.clamped_ticks += 1
            self.stats.clamp_position += pos_hits
            self.stats.clamp_velocity += vel_hits
            now = self.clock.now()
            if now - self._last_clamp_log >= self.config.clamp_log_interval_s:
                self._last_clamp_log = now
                names = [self.robot.channels[i].name
                         for i in np.flatnonzero((out != np.clip(out, self.lower, self.upper))
                                                 | (limited != step))][:6]
                log.warning("clamped frame (%d position, %d velocity) on %s; %d clamped ticks so far",
                            pos_hits, vel_hits, ", ".join(names), self.stats.clamped_ticks)
        return frame

    def _watch_driver(self) -> None:
        """ros2_control's semantics: a fault means hold (and play() refuses motion); after
        reconnection the commanded state becomes the robot's and the hold stays until the
        next gesture, which ramps from there within the velocity limits."""
        state = self.driver.state
        if state != self._driver_state:
            if state == "fault":
                self.stop(f"driver fault: {self.driver.health().last_error}")
            elif state == "ok" and self._driver_state == "fault":
                self._adopt_robot_state()
            self._driver_state = state

    def _adopt_robot_state(self) -> None:
        """After a reconnection: the measured state if the driver reports one, else the last
        frame the robot received (a controller that lost its link holds that)."""
        measured = None
        try:
            measured = self.driver.read()
        except Exception as exc:  # noqa: BLE001 - fall back to the last frame sent
            log.error("driver read after reconnection failed: %s", exc)
        if measured is not None and (np.shape(measured) != self.position.shape
                                     or not np.all(np.isfinite(measured))):
            measured = None
        state = np.clip(measured, self.lower, self.upper) if measured is not None \
            else self.driver.last_sent()
        if state is not None:
            self.position = np.asarray(state, dtype=float).copy()
        self.velocity[:] = 0.0
        self._base_from = self.position.copy()
        self.reconnections += 1
        source = "measured" if measured is not None else "last commanded"
        if self._base_path is not None:   # the shutdown ease, begun while the link was down
            self._replan_base()
            log.warning("driver reconnected; the ease goes on from the robot's %s state", source)
            return
        self.hold_reason = self._hold_text("driver fault cleared (reconnected): holding until an operator resumes")
        log.warning("driver reconnected; holding at the robot's %s state", source)
