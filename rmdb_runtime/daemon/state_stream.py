"""The live state stream: what the robot does, sampled off the tick and fanned out to subscribers.

In process: `stream.subscribe(topics, rate_hz, queue_len) -> Subscription`, an async iterator
of message dicts (`async for msg in sub`), ended by `sub.close()` or when the stream drops it.
On the control socket: `{"cmd": "watch", "rate_hz": 30, "topics": ["joints", "ticks"]}` (or the
same under "args") is answered once, then every message is one JSON line until the client
closes; `rmdb watch` prints them.

Message: {"topic": str, "t_s": float (the daemon's clock, as in the interaction log),
"data": {...}}. Topics and their data:

    joints       sampled. names [42 channel names], commanded [42] (the executor's last frame,
                 rounded to 1e-6 like every joint value here),
                 measured [42] or null (the driver's read(); null where the hardware reports
                 none), holding, hold_reason
    gestures     sampled. layers: {layer: {gesture, params, frame, frames, progress (0..1),
                 transition (blend|direct|rrt|null), held (a finished track holding its end),
                 pending (a gesture whose transition is being planned)}}
    people       sampled. people [{id, position_m [x, y, z]}], speaker (whom the camera sees
                 speaking), last_speaker (who spoke last)
    speech       sampled. speaking (bool), face (the face layer's track), emotion (from it)
    ticks        sampled. ticks, missed, rate_hz, lateness_ms and compute_ms {p50, p99, max}
                 over the last second of ticks, clamped_ticks, write_failures, plans_late
    driver       sampled. the driver's Health (backend, state, frames_written, frames_dropped,
                 frames_clamped, frames_over_velocity, hold_frames, errors, reconnects,
                 last_error, since_s), faulted, reconnections (executor), stall_guard
    utterance    event. sentence, speaker, keywords {word: weight}, people (how many),
                 utterance_end_s (when heard)
    rule         event. rule, score, utterance, speaker, sentence, emotion, gestures,
                 interrupted, posteffect, selected_s, first_setpoint_s, speech_start_s
    interaction  event. every interaction-log record as written (rule selections, presence)

Sampled topics come at each subscriber's rate (at most the executor's); events as they happen.
All of it runs on the event loop but never inside a tick: one task samples at the rate due
(a few array copies), half a tick period after a tick on the real clock (in the slack between
two ticks, never just before a deadline); subscribers serialise what they get. A subscriber that does not keep
up is dropped the moment its bounded queue is full (logged and counted; `on_close` is called,
the watch connection is closed): nothing ever waits for a subscriber. Messages are shared
between subscribers: read them, never mutate them. `publish()` feeds any topic from outside
(event topics, and `rmdb replay` serving a recording).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections import deque
from typing import Callable, Iterable

import numpy as np

from ..wire import WireError, is_finite_number

log = logging.getLogger("rmdb.stream")

SAMPLED_TOPICS = ("joints", "gestures", "people", "speech", "ticks", "driver")
EVENT_TOPICS = ("utterance", "rule", "interaction")
TOPICS = SAMPLED_TOPICS + EVENT_TOPICS
DEFAULT_RATE_HZ = 30.0
MIN_RATE_HZ = 0.1
DEFAULT_QUEUE_LEN = 256      # ~1.4 s of every topic at 30 Hz before a stuck subscriber is dropped
MAX_QUEUE_LEN = 10_000
# joint values on the stream are rounded to 1e-6 of their unit (rad or stroke): far below any
# sensor, and the JSON is a third shorter and cheaper to write
JOINT_DECIMALS = 6
MAX_SUBSCRIBERS = 32         # each costs a queue and its serialisation; more is a leak or a flood


class Subscription:
    """One subscriber: an async iterator of messages over a bounded queue (see the module)."""

    def __init__(self, stream: "StateStream", topics: frozenset[str], rate_hz: float, queue_len: int,
                 on_close: Callable[[], None] | None):
        self.topics = topics
        self.rate_hz = rate_hz
        self.period_s = 1.0 / rate_hz
        self.queue_len = queue_len
        self.delivered = 0          # messages handed to the iterator
        self.coalesced = 0          # samples never taken: the loop stalled past them (see _sample_due)
        self.dropped_reason: str | None = None
        self.next_due_s = 0.0       # monotonic time its next sample is due
        self._stream = stream
        self._queue: deque[dict] = deque()
        self._ready = asyncio.Event()
        self._closed = asyncio.Event()
        self._on_close = on_close

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def offer(self, message: dict) -> bool:
        """Queue `message` without waiting; a full queue drops this subscriber (False)."""
        if self._closed.is_set():
            return False
        if len(self._queue) >= self.queue_len:
            self._stream.note_dropped(self)
            self._end(f"slow subscriber: {self.queue_len} messages waiting")
            return False
        self._queue.append(message)
        self._ready.set()
        return True

    def close(self) -> None:
        """Unsubscribe (idempotent); the iterator ends after what is queued."""
        self._end(None)

    def _end(self, reason: str | None) -> None:
        if self._closed.is_set():
            return
        if reason is not None:
            self.dropped_reason = reason
            self._queue.clear()    # a stuck reader will not read them; free them now
            log.warning("stream subscriber dropped (%s)", reason)
        self._closed.set()
        self._ready.set()
        self._stream.unsubscribe(self)
        if self._on_close is not None:
            try:
                self._on_close()
            except Exception:  # noqa: BLE001 - a subscriber's callback must not break the stream
                log.exception("stream subscriber's on_close failed")

    async def wait_closed(self) -> str | None:
        """Until closed or dropped; the reason it was dropped (None when closed)."""
        await self._closed.wait()
        return self.dropped_reason

    def take_ready(self) -> list[dict]:
        """Every message queued now, without waiting (a writer batches them into one send)."""
        out = list(self._queue)
        self._queue.clear()
        self.delivered += len(out)
        return out

    def __aiter__(self):
        return self

    async def __anext__(self) -> dict:
        while not self._queue:
            if self._closed.is_set():
                raise StopAsyncIteration
            self._ready.clear()
            await self._ready.wait()
        self.delivered += 1
        return self._queue.popleft()


def check_topics(topics) -> frozenset[str]:
    """None or [] = every topic; otherwise known topic names (WireError bad_params naming
    the unknown one)."""
    if topics is None:
        return frozenset(TOPICS)
    if isinstance(topics, str) or not isinstance(topics, (list, tuple, set, frozenset)):
        raise WireError("bad_params", f"'topics' must be a list of topic names, got {topics!r:.80}")
    unknown = [t for t in topics if t not in TOPICS]
    if unknown:
        raise WireError("bad_params", f"'topics': unknown topic {unknown[0]!r:.80}; "
                                      f"topics are {', '.join(TOPICS)}")
    return frozenset(topics) or frozenset(TOPICS)


class StateStream:
    """The publisher: subscriptions, the sampling task (`run`), `publish` for events."""

    def __init__(self, sample: Callable[[Iterable[str]], dict[str, dict]] | None,
                 now: Callable[[], float], max_rate_hz: float,
                 tick_phase: Callable[[], tuple[float, float] | None] | None = None):
        """sample(topics) -> {topic: data} for the sampled topics asked (None: a stream fed
        by publish() only, e.g. a replay); now(): the t_s of messages; tick_phase() ->
        (time.monotonic() of the last tick, tick period) or None: samples are then taken half
        a period after a tick, in the slack between two, never just before a deadline."""
        self._sample = sample
        self._tick_phase = tick_phase
        self.now = now
        self.max_rate_hz = float(max_rate_hz)
        self.subscribers: list[Subscription] = []
        self.dropped = 0            # subscribers dropped for not keeping up
        self.samples = 0
        self.coalesced = 0          # samples skipped over a loop stall longer than a period (all subscribers)
        self.sample_s_max = 0.0     # the slowest sampling pass (it runs between ticks)
        self._changed = asyncio.Event()

    # ---- subscriptions -----------------------------------------------------------------------
    def subscribe(self, topics=None, rate_hz: float = DEFAULT_RATE_HZ, queue_len: int = DEFAULT_QUEUE_LEN,
                  on_close: Callable[[], None] | None = None) -> Subscription:
        """A new subscriber to `topics` (None: all) with sampled topics at `rate_hz`; WireError
        (bad_params, naming the key) for a bad argument or too many subscribers."""
        chosen = check_topics(topics)
        if not is_finite_number(rate_hz) or not MIN_RATE_HZ <= rate_hz <= self.max_rate_hz:
            raise WireError("bad_params", f"'rate_hz' must be a number in [{MIN_RATE_HZ:g}, "
                                          f"{self.max_rate_hz:g}] (the executor's rate), got {rate_hz!r:.40}")
        if isinstance(queue_len, bool) or not isinstance(queue_len, int) or not 1 <= queue_len <= MAX_QUEUE_LEN:
            raise WireError("bad_params", f"'queue_len' must be an integer in [1, {MAX_QUEUE_LEN}], "
                                          f"got {queue_len!r:.40}")
        if len(self.subscribers) >= MAX_SUBSCRIBERS:
            raise WireError("busy", f"{MAX_SUBSCRIBERS} stream subscribers already; close one first")
        sub = Subscription(self, chosen, float(rate_hz), queue_len, on_close)
        sub.next_due_s = time.monotonic()
        self.subscribers.append(sub)
        self._changed.set()
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        if sub in self.subscribers:
            self.subscribers.remove(sub)
        if not sub.closed:
            sub.close()

    def note_dropped(self, sub: Subscription) -> None:
        self.dropped += 1

    def close(self) -> None:
        """End every subscription (daemon shutdown)."""
        for sub in list(self.subscribers):
            sub.close()

    # ---- publishing --------------------------------------------------------------------------
    def publish(self, topic: str, data: dict, t_s: float | None = None) -> int:
        """Offer one message on `topic` to every subscriber of it, now; how many took it.
        Call it on the event loop."""
        if not self.subscribers:
            return 0
        msg = {"topic": topic, "t_s": self.now() if t_s is None else t_s, "data": data}
        return sum(sub.offer(msg) for sub in list(self.subscribers) if topic in sub.topics)

    async def run(self) -> None:
        """Sample the topics due, at each subscriber's rate (a task of the daemon)."""
        while True:
            if not self.subscribers or self._sample is None:
                self._changed.clear()
                await self._changed.wait()
                continue
            phase = self._tick_phase() if self._tick_phase is not None else None
            slack_s = 0.5 * phase[1] if phase is not None else 0.0
            wake_s = self._between_ticks(min(s.next_due_s for s in self.subscribers), phase)
            self._changed.clear()
            delay_s = wake_s - time.monotonic()
            if delay_s > 0:
                # a timer or a new subscriber (it may be due sooner) wakes us: no task per sample
                timer = asyncio.get_running_loop().call_later(delay_s, self._changed.set)
                try:
                    await self._changed.wait()
                finally:
                    timer.cancel()
                if time.monotonic() < wake_s:
                    continue
            self._sample_due(max(wake_s, time.monotonic()), slack_s)

    @staticmethod
    def _between_ticks(due_s: float, phase: tuple[float, float] | None) -> float:
        """The mid-slack moment (half a period after a tick) nearest `due_s`: the first one
        after `due_s` less half a period. Not the first one after `due_s` itself: ticks jitter,
        so a subscriber at the tick rate whose due time falls just after one mid-slack moment
        would be pushed to the next, one whole period late, and lose a sample."""
        if phase is None:
            return due_s
        last_tick_s, period_s = phase
        mid_s = last_tick_s + 0.5 * period_s
        return mid_s + max(0.0, math.ceil((due_s - 0.5 * period_s - mid_s) / period_s)) * period_s

    def _sample_due(self, now_s: float, slack_s: float = 0.0) -> None:
        """Sample for every subscriber due by `now_s` + `slack_s` (the mid-slack moment nearest
        its due time has come). Its schedule advances a period; when the loop stalled a period
        or more past it, the samples it missed are not sent late in a burst (they would all be
        the state of now): they are counted as coalesced and the schedule restarts from now."""
        due = [s for s in self.subscribers if s.next_due_s - slack_s <= now_s]
        topics = set().union(*(s.topics for s in due)).intersection(SAMPLED_TOPICS)
        if not due:
            return
        t0 = time.perf_counter()
        t_s = self.now()
        data = self._sample(topics) if topics else {}
        messages = {topic: {"topic": topic, "t_s": t_s, "data": d} for topic, d in data.items()}
        for sub in due:
            for topic in SAMPLED_TOPICS:
                if topic in sub.topics and topic in messages and not sub.offer(messages[topic]):
                    break
            sub.next_due_s += sub.period_s
            if sub.next_due_s <= now_s:   # fell behind (a stalled loop): no burst of catch-up samples
                missed = int((now_s - sub.next_due_s) // sub.period_s) + 1
                sub.coalesced += missed
                self.coalesced += missed
                sub.next_due_s = now_s + sub.period_s
        self.samples += 1
        self.sample_s_max = max(self.sample_s_max, time.perf_counter() - t0)

    def status(self) -> dict:
        return {"subscribers": len(self.subscribers), "dropped": self.dropped, "samples": self.samples,
                "coalesced": self.coalesced,
                "sample_ms_max": round(1e3 * self.sample_s_max, 3),
                "rates_hz": [s.rate_hz for s in self.subscribers]}


def measured_frame(driver, shape: tuple[int, ...]) -> np.ndarray | None:
    """The driver's measured frame, None where it reports none of `shape` or its read fails:
    the stream and `rmdb status` answer whatever the driver does (a failure is logged)."""
    try:
        frame = driver.read()
    except Exception as exc:  # noqa: BLE001 - see the docstring
        log.debug("driver read for the stream or status failed: %s", exc)
        return None
    if frame is None or np.shape(frame) != shape:
        return None
    return frame


def _floats(a) -> list:
    """A vector as a list of floats rounded to JOINT_DECIMALS, non-finite values as None
    (strict JSON)."""
    values = np.round(np.asarray(a, dtype=float), JOINT_DECIMALS)
    if np.all(np.isfinite(values)):
        return values.tolist()
    return [float(v) if math.isfinite(v) else None for v in values]


def _pcts_ms(values: np.ndarray) -> dict:
    if values.size == 0:
        return {"p50": 0.0, "p99": 0.0, "max": 0.0}
    p50, p99, top = np.percentile(values, (50, 99, 100)) * 1e3
    return {"p50": float(p50), "p99": float(p99), "max": float(top)}


class RuntimeSampler:
    """Reads the daemon's state for the sampled topics; called by the stream task between
    ticks, never by a tick. Public parts only (executor.status, layer_progress, the driver's
    health and read, the presence tracker, the speech backend)."""

    def __init__(self, robot, executor, driver, presence, speech):
        self.robot = robot
        self.executor = executor
        self.driver = driver
        self.presence = presence
        self.speech = speech
        self.names = [c.name for c in robot.channels]
        self._readers = {"joints": self.joints, "gestures": self.gestures, "people": self.people,
                         "speech": self.speech_state, "ticks": self.ticks, "driver": self.driver_health}

    def __call__(self, topics: Iterable[str]) -> dict[str, dict]:
        return {topic: self._readers[topic]() for topic in topics}

    def joints(self) -> dict:
        ex = self.executor
        return {"names": self.names, "commanded": _floats(ex.position), "measured": self.measured(),
                "holding": ex.holding, "hold_reason": ex.hold_reason}

    def measured(self) -> list | None:
        frame = measured_frame(self.driver, self.executor.position.shape)
        return None if frame is None else _floats(frame)

    def gestures(self) -> dict:
        return {"layers": self.executor.layer_progress(), "holding": self.executor.holding}

    def people(self) -> dict:
        return {"people": [{"id": p.id, "position_m": list(p.position_m)}
                           for p in self.presence.people.values()],
                "speaker": self.presence.current_speaker, "last_speaker": self.presence.last_speaker}

    def speech_state(self) -> dict:
        face = self.executor.layer_progress().get("face", {}).get("gesture")
        emotion = None
        if face and face.startswith("FACE_"):
            emotion = face[len("FACE_"):].removesuffix("_SPEAKING")
        return {"speaking": bool(self.speech.speaking()), "face": face, "emotion": emotion}

    def ticks(self) -> dict:
        st = self.executor.stats
        window = st.lateness_s.size
        last = min(st.n, window, max(1, int(round(self.executor.config.rate_hz))))
        idx = np.arange(st.n - last, st.n) % window
        return {"ticks": st.n, "missed": st.missed, "rate_hz": self.executor.config.rate_hz,
                "lateness_ms": _pcts_ms(st.lateness_s[idx]), "compute_ms": _pcts_ms(st.compute_s[idx]),
                "clamped_ticks": st.clamped_ticks, "write_failures": st.write_failures,
                "plans_late": st.plans_late}

    def tick_phase(self) -> tuple[float, float] | None:
        """(time.monotonic() of the last tick, period) on the real clock, else None."""
        guard = self.executor.guard
        return (guard.last_feed_s, self.executor.period_s) if guard is not None else None

    def driver_health(self) -> dict:
        health = dict(vars(self.driver.health()))   # a fresh copy of flat fields: no asdict()
        guard = self.executor.guard
        health.update(faulted=self.driver.state == "fault", reconnections=self.executor.reconnections,
                      stall_guard=guard.status() if guard is not None else None)
        return health


def utterance_data(event) -> dict:
    """The `utterance` topic's data for a selector Event of kind utterance."""
    return {"sentence": event.sentence, "speaker": event.speaker.id if event.speaker else None,
            "keywords": dict(event.keywords), "people": len(event.people), "utterance_end_s": event.t_s}


RULE_FIELDS = ("rule", "score", "utterance", "speaker", "sentence", "emotion", "gestures", "interrupted",
               "posteffect", "selected_s", "first_setpoint_s", "speech_start_s", "event")


def rule_data(record: dict) -> dict | None:
    """The `rule` topic's data for an interaction record of a rule selection (None otherwise)."""
    if "rule" not in record:
        return None
    return {k: record.get(k) for k in RULE_FIELDS}
