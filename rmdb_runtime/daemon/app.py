"""The daemon: builds every component from config and runs them in one asyncio TaskGroup.

Owned tasks (named): the executor's tick loop, the watchdog, the rule watcher (hot reload),
the selector loop (events -> rules -> performer), the idle timer, the KV snapshot, the people
publisher, the gaze tracker and the sensors when configured, and the virtual clock's pump
when the clock is virtual; the control socket serves beside them. `Runtime`'s public methods
(hear, person_at, leave, gesture, say, stop, shutdown, subscribe, status, ready) are what the
control handlers, the demo, the benches and the tests drive it through. A component that crashes is logged and
restarted with backoff while the rest keep running. SIGTERM/SIGINT ease the robot to
neutral, then everything shuts down in order (tasks, driver, KV, socket). A second signal
during the ease holds at once.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import os
import signal
import sys
import time
from typing import Callable

import numpy as np

from ..drivers import make_driver

from ..clock import VirtualClock, make_clock
from ..config import FILE_MICROPHONE, Config
from .. import wire
from .control import ControlServer, RequestError
from .dialogue import make_speech
from ..errors import DriverFaultError
from .executor import Executor
from .gaze_tracker import GazeTracker
from .handlers import make_handlers
from ..motiondb.library import library_from_config
from .interaction_log import InteractionLog
from .metrics import RuntimeMetrics
from .recorder import Recorder
from ..interaction.keywords import extract_keywords
from ..interaction.vocabulary import NAME_KEY_PREFIX, Vocabulary, build_vocabulary, names_from_kv
from ..kv import KVError, open_store
from .performer import Performer
from .planners import effective_planner, make_planner
from .presence import PresenceTracker
from . import realtime
from ..robot import load_description
from ..robot.collision import SelfCollisionChecker
from ..bounded import BoundedWorker
from ..interaction.budget import RuleGuard
from ..interaction.rules import Emotion, Interaction, Person, RuleSet
from .sdnotify import SystemdNotifier
from .selector import Event, Selector
from .state_stream import (DEFAULT_QUEUE_LEN, DEFAULT_RATE_HZ, RuntimeSampler, StateStream, measured_frame, rule_data,
                           utterance_data)

log = logging.getLogger("rmdb.runtime")

SNAPSHOT_INTERVAL_S = 5.0
# events waiting for the selector beyond this many are refused: an utterance that would be
# answered seconds late is stale, and an unbounded backlog grows without end under a flood
EVENT_QUEUE_MAX = 64
WATCHDOG_CHECK_S = 1.0  # how often the watchdog looks at the tick count (at most)
# worker threads (gesture synthesis, the planner pool's plumbing) hand the GIL back to the
# ticking loop within this long, instead of CPython's default 5 ms
GIL_SWITCH_INTERVAL_S = 0.0002


def rss_mb() -> float:
    """Resident set size of this process (Linux /proc), MB."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


class Runtime:
    def __init__(self, config: Config, clock_speed: float | None = 1.0, charge_compute: bool = False):
        """clock_speed: on a virtual clock, how much faster than real time (None: as fast as
        the CPU allows); ignored on the real clock. charge_compute: on a virtual clock, work
        (keywords, rules, synthesis, planning) takes its measured CPU time of simulated time,
        as on the robot, instead of none (clock.VirtualClock)."""
        try:
            self._build(config, clock_speed, charge_compute)
        except BaseException:
            # a step after the planner that fails (a missing rule directory, a bad console.listen)
            # must not leave its worker process for the interpreter's exit to trip over
            if getattr(self, "executor", None) is not None:
                self.executor.close()
            raise

    def _build(self, config: Config, clock_speed: float | None, charge_compute: bool) -> None:
        self.config = config
        self.robot = load_description(config.robot_description)
        self.clock = make_clock(config.clock)
        if isinstance(self.clock, VirtualClock):
            self.clock.charge_compute = charge_compute
        self.driver = make_driver(config.driver_name, self.robot, config.driver, clock=self.clock,
                                  rate_hz=config.executor.rate_hz)
        self.checker = SelfCollisionChecker(self.robot)
        self.checker.warm_up()
        # simulated time: plans take zero time, deterministically (config itself is left as is)
        self.planner_choice = effective_planner(config.executor.planner,
                                                isinstance(self.clock, VirtualClock),
                                                charged=getattr(self.clock, "charge_compute", False))
        planner = make_planner(self.planner_choice, self.robot, self.checker, config.executor.rate_hz,
                               config.transition, config.robot_description, clock=self.clock)
        self.executor = Executor(self.robot, self.driver, self.clock, config.executor, planner)
        self.library = library_from_config(config, self.robot)
        self.ruleset = RuleSet(config.rules.directory, config.rules.import_budget_s)
        self.rule_guard = RuleGuard.from_config(config.rules)
        self.rule_reloader = BoundedWorker("rmdb-rule-reload")  # a daemon thread: never joined at exit
        self.speech = make_speech(config.tts, self.clock, config.executor.rate_hz)
        self.performer = Performer(self.executor, self.library, self.speech, self.clock,
                                   parametric=config.rules.parametric,
                                   interruptible=config.executor.interruptible)
        self.interaction_log = InteractionLog(config.interactions_path)
        self.kv = None  # opened in run(): it may need the network
        self.selector: Selector | None = None
        self.presence = PresenceTracker(self.clock, self.interaction_log, self.submit)
        self.gaze = GazeTracker(self.robot, self.executor, self.presence, self.clock, config.gaze,
                                config.executor.rate_hz)
        self.listener = None
        self._recognizer = None          # spawned before ticking, until the speech loop takes it
        self.vocabulary = Vocabulary()   # what the rules listen for; rebuilt on reloads and new names
        self._vocabulary_from = None
        self.camera = None
        # the live state stream (watch, the console, recordings): sampled off the tick
        sampler = RuntimeSampler(self.robot, self.executor, self.driver, self.presence, self.speech)
        self.stream = StateStream(sampler, self.clock.now, config.executor.rate_hz, sampler.tick_phase)
        self.interaction_log.subscribe(self._stream_record)
        self.metrics = RuntimeMetrics(self)   # /metrics: read at scrape, histograms folded in each second
        self.interaction_log.subscribe(self.metrics.on_record)
        self.recorder = (Recorder(self.stream, config.recording, config.path)
                         if config.recording.path is not None else None)
        self.events: asyncio.Queue = asyncio.Queue(maxsize=EVENT_QUEUE_MAX)
        self.events_refused = 0
        self.event_failures = 0  # events whose handling raised (answered with the error)
        self.last_event_s = self.clock.now()
        self.restarts: dict[str, int] = {}
        self.control = ControlServer(config.control.socket_path, make_handlers(self),
                                     config.control.max_line_bytes,
                                     idle_timeout_s=config.control.idle_timeout_s)
        self.console = None   # the web operator console, when console.listen is set
        if config.console.listen:
            from .console import ConsoleServer, LiveSource   # aiohttp only where the console is on

            self.console = ConsoleServer(LiveSource(self), config.console)
        self.clock_speed = clock_speed
        self.started_s = time.monotonic()
        self.ready = asyncio.Event()   # set once the control server is up and every task started
        self._shutdown = asyncio.Event()
        self._signals = 0
        self.notifier = SystemdNotifier()
        self.tick_stalls = 0  # watchdog periods in which the executor did not tick
        self.scheduling = realtime.Scheduling(config.executor.realtime_priority)   # set in run()

    async def run(self) -> int:
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, self._on_signal, sig)
        kvc = self.config.kv
        self.kv = await open_store(kvc.backend, kvc.namespace, url=kvc.url,
                                   snapshot_path=kvc.snapshot_path, check=False)
        try:
            if await self.kv.get("robot.name") is None:
                await self.kv.set("robot.name", self.config.rules.robot_name)
        except KVError as exc:
            log.error("KV store not reachable at start (%s); continuing, it reconnects on use", exc)
        self.selector = Selector(self.ruleset, self.kv, self.performer, self.clock,
                                 self.interaction_log, self.config.rules.locations,
                                 self.config.rules.fallback_sentence, self.rule_guard,
                                 present=lambda pid: pid in self.presence.people)
        self.driver.open()
        self.driver.warm_up()  # numba kernels compile (or load from cache) before the first tick
        # the gesture path's kernels too (the planner's are warm in its process already), in a
        # thread: a cold cache compiles for seconds, and the loop still answers signals meanwhile
        t0 = time.perf_counter()
        await asyncio.to_thread(self.library.warm_up)
        log.info("gesture kernels warm in %.2f s", time.perf_counter() - t0)
        # wordfreq's tables load on the first scoring (~0.4 s): here, before ticking, not in a tick
        self.keywords("hello")
        self._prepare_speech()
        # the first vocabulary and the recogniser's spawn here, not in worker threads once the
        # loop is real-time: a SCHED_OTHER thread holding the GIL that the machine's load
        # preempts makes the SCHED_FIFO loop wait for it (priority inversion through the GIL)
        await self._first_vocabulary()
        self._recognizer = self._new_recognizer(wait=False) if self.config.speech.backend != "text" else None
        # everything built so far lives as long as the daemon: keep it out of the collector's
        # full passes, which otherwise scan it all inside some unlucky tick
        gc.collect()
        gc.freeze()
        self.presence.store = self.kv
        # real-time from here (start-up's loading and compiling done): the loop that ticks, only
        # on the real clock (a virtual clock runs flat out: at SCHED_FIFO it would hog a core)
        if not isinstance(self.clock, VirtualClock):
            self.scheduling = realtime.enter(self.config.executor.realtime_priority)
        elif self.scheduling.requested_priority:
            self.scheduling.error = "virtual clock: never real-time (it runs as fast as it can)"
        try:
            await self.control.start()
            if self.console is not None:
                await self.console.start()
            async with asyncio.TaskGroup() as tg:
                tasks = self._start_tasks(tg)
                log.info("ready: driver %s, %d gestures, control socket %s",
                         self.config.driver_name, len(self.library.names()), self.control.path)
                self.notifier.notify("READY=1")
                self.ready.set()
                await self._shutdown.wait()
                self.notifier.notify("STOPPING=1")
                await self.control.close()  # no new commands while we ease out
                if self.console is not None:
                    await self.console.close()
                for name in ("rules", "selector", "idle"):   # nothing new starts from here
                    tasks[name].cancel()
                self._log_unanswered()
                await self.performer.close()
                if self._signals < 2:
                    log.info("shutting down: easing to the neutral pose")
                    ease = tg.create_task(self.executor.ease_to_neutral(), name="ease-to-neutral")
                    second = tg.create_task(self._second_signal(), name="second-signal")
                    await asyncio.wait({ease, second}, return_when=asyncio.FIRST_COMPLETED)
                    second.cancel()
                    if not ease.done():
                        ease.cancel()
                        self.executor.stop("second signal during shutdown")
                for task in tasks.values():
                    task.cancel()
        finally:
            if self.recorder is not None:
                self.recorder.close()   # after the ease: the recording ends at neutral
            self.stream.close()
            await self.control.close()
            if self.console is not None:
                await self.console.close()
            if self._recognizer is not None:   # spawned, never taken by the speech loop
                self._recognizer.close()
            self.driver.close()
            self.executor.close()
            await self.kv.close()
            self.interaction_log.close()
            for sig in (signal.SIGTERM, signal.SIGINT):
                loop.remove_signal_handler(sig)
            self.scheduling.leave()
        s = self.executor.status()
        log.info("stopped after %d ticks (%d missed, %d clamped)", s["ticks"], s["missed"],
                 s["clamped_ticks"])
        return 0

    def _start_tasks(self, tg: asyncio.TaskGroup) -> dict[str, asyncio.Task]:
        """Every long-lived task of the daemon, by name, in the daemon's TaskGroup."""
        loops = {"executor": self.executor.run, "watchdog": self._watchdog_loop,
                 "rules": self._watch_rules, "selector": self._select_loop, "idle": self._idle_loop,
                 "kv": self._snapshot_loop, "people": self.presence.run, "stream": self.stream.run,
                 "metrics": self.metrics.run, "vocabulary": self._vocabulary_loop}
        if self.config.gaze.track_speaker and self.config.rules.parametric:
            # the NP systems (thesis 6.2.2) assume people in front: no parameter anywhere,
            # the gaze's phi/theta included (6.2.1 credits them to parameterisation)
            loops["gaze"] = self.gaze.run
        if self.recorder is not None:
            loops["recorder"] = self.recorder.run
        if self.config.camera.backend == "opencv":
            loops["camera"] = self._camera_loop
        if self.config.speech.backend != "text":
            loops["speech"] = self._speech_loop
        supervised = {"rules": "rule-watcher", "idle": "idle-timer", "kv": "kv-snapshot",
                      "people": "people-publisher", "stream": "state-stream", "vocabulary": "vocabulary"}
        tasks = {name: tg.create_task(self.supervise(supervised.get(name, name), loop), name=name)
                 for name, loop in loops.items()}
        if isinstance(self.clock, VirtualClock):
            tasks["virtual-clock"] = tg.create_task(self.clock.run(speed=self.clock_speed),
                                                    name="virtual-clock")
        return tasks

    async def supervise(self, name: str, factory) -> None:
        """Run factory(); if it raises, log it and start it again with backoff (0.1 s .. 5 s)."""
        backoff = 0.1
        while True:
            try:
                await factory()
                return
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001 - one component's bug must not stop the robot
                self.restarts[name] = self.restarts.get(name, 0) + 1
                log.exception("%s crashed; restarting in %.1f s", name, backoff)
                await asyncio.sleep(backoff)
                backoff = min(backoff * 2.0, 5.0)

    async def _watchdog_loop(self) -> None:
        """Feed systemd's watchdog (WatchdogSec=) only while the executor ticks, so a loop or
        an executor that stops ticking gets the daemon restarted; log a tick stall either way.
        (A loop blocked outright cannot run this: the executor's StallGuard thread holds the
        robot meanwhile, and systemd's missing WATCHDOG=1 ends the process.)"""
        period_s = (self.notifier.watchdog_s or 2 * WATCHDOG_CHECK_S) / 2
        period_s = min(period_s, WATCHDOG_CHECK_S)
        last_ticks, stalled = self.executor.stats.n, False
        while True:
            await asyncio.sleep(period_s)  # wall time, on any clock: this watches the machine
            ticks = self.executor.stats.n
            if ticks > last_ticks:
                self.notifier.notify("WATCHDOG=1")
                if stalled:
                    log.warning("executor ticking again")
                stalled = False
            elif not stalled and not isinstance(self.clock, VirtualClock):
                stalled = True
                self.tick_stalls += 1
                log.error("executor has not ticked for %.1f s", period_s)
            last_ticks = ticks

    def _prepare_speech(self) -> None:
        """Before ticking: the imports the speech loop would otherwise do on the loop (~50 ms
        under load), and a file microphone's resampler (~1 s: read_pcm's scipy.signal)."""
        sc = self.config.speech
        if sc.backend == "text":
            return
        from ..sensors import backends, listener, recognizer_process  # noqa: F401 - imported for the loop
        from ..sensors.speech import load_resampler

        if sc.device and sc.device.startswith(FILE_MICROPHONE):
            load_resampler()

    def _new_recognizer(self, wait: bool):
        """The recogniser process for speech.backend (spawned; with `wait`, ready)."""
        from ..sensors.backends import whisper_settings
        from ..sensors.language_model import BiasSettings
        from ..sensors.recognizer_process import ProcessRecognizer
        from ..sensors.speech import EndpointConfig

        sc = self.config.speech
        # in a process of its own: the decoder holds the GIL while it decodes
        return ProcessRecognizer(sc.backend, sc.vosk_model,
                                 EndpointConfig(sc.vad_window_s, sc.vad_ratio, sc.vad_mode, sc.speculate_s),
                                 BiasSettings(sc.phrase_weight, sc.general_share, phrase_grammar=sc.phrase_grammar,
                                              min_agreement=sc.min_agreement), sc.streaming, whisper_settings(sc),
                                 wait=wait)

    async def _speech_loop(self) -> None:
        """Microphone -> recogniser thread -> utterance events (speech.backend != text)."""
        from ..sensors.listener import SpeechListener

        sc = self.config.speech
        # the one spawned before ticking; after a crash, a new one (spawned off the loop)
        recognizer, self._recognizer = self._recognizer, None
        try:
            if recognizer is None:
                recognizer = await self.clock.run_blocking(self._new_recognizer, False)
            await recognizer.ready()   # the loop watches its pipe while the model loads
            # the robot's voice reaches the microphone only when it plays through a loudspeaker
            tc = self.config.tts
            audible = tc.backend == "espeak" and tc.output == "sounddevice"
            self.listener = SpeechListener(recognizer, self._on_utterance, sc.device,
                                           gate=self.speech.speaking if audible else None)
            if sc.rules_vocabulary and self._vocabulary_from is not None:   # else: when it is built
                self.listener.set_vocabulary(self.vocabulary)
            log.info("listening: %s on %s", sc.backend, sc.device or "the default microphone")
            await self.listener.run()
        finally:
            if recognizer is not None:
                await self.clock.run_blocking(recognizer.close)
        log.info("speech source ended (%d utterances)", self.listener.utterances)

    async def _camera_loop(self) -> None:
        """Camera -> speaker detector thread -> people, speaker, arrivals (camera.backend opencv)."""
        from ..sensors.camera import CameraWatcher

        self.camera = CameraWatcher(self.config.camera, self.presence.on_detection)
        log.info("camera: %s", self.config.camera.source)
        await self.camera.run()

    def _on_utterance(self, utt, stream_t0: float) -> None:
        """A recognised utterance becomes an event dated at its end-of-utterance mark."""
        keywords = self.keywords(utt.text, utt.confidences)
        latency_s = max(0.0, time.monotonic() - (stream_t0 + utt.end_s))  # end of speech -> keywords
        if self.listener is not None:
            self.listener.record_latency(latency_s)
        speaker = self.presence.get(self.presence.current_speaker)
        log.info("heard %r (keywords %.0f ms after its end)", utt.text, 1e3 * latency_s)
        ended_s = self.clock.now() - latency_s
        event = Event("utterance", ended_s, sentence=utt.text, keywords=keywords,
                      speaker=speaker, people=self.presence.snapshot(),
                      start_s=ended_s - max(0.0, utt.end_s - utt.start_s))
        self.submit(event)

    def keywords(self, sentence: str, confidences: dict[str, float] | None = None):
        """Scored keywords (Table 5.1) of a sentence, with the names and the words the rules
        listen for that the vocabulary has now."""
        return extract_keywords(sentence, self.config.rules.language, confidences,
                                self.vocabulary.names | set(self.config.speech.names),
                                self.config.rules.stopwords_file, self.vocabulary.words,
                                self.config.speech.min_confidence)

    async def _vocabulary_source(self) -> tuple[tuple, set[str]]:
        """What the vocabulary is built from (rules generation, names, places) and the names."""
        names = set(self.config.speech.names) | names_from_kv(await self.kv.snapshot(NAME_KEY_PREFIX))
        return (self.ruleset.generation, tuple(sorted(names)), tuple(sorted(self.config.rules.locations))), names

    def _use_vocabulary(self, vocabulary, source: tuple) -> None:
        self.vocabulary, self._vocabulary_from = vocabulary, source
        if self.listener is not None and self.config.speech.rules_vocabulary:
            self.listener.set_vocabulary(self.vocabulary)
        log.info("vocabulary: %d words, %d names", len(self.vocabulary.words), len(self.vocabulary.names))

    async def _first_vocabulary(self) -> None:
        """Before ticking: the vocabulary, built on the loop (~10-60 ms); an unreachable KV
        store leaves it to the vocabulary loop."""
        try:
            source, names = await self._vocabulary_source()
        except KVError as exc:
            log.error("KV store not reachable for the names (%s); the vocabulary is built once it is", exc)
            return
        self._use_vocabulary(build_vocabulary(self.ruleset.rules(), self.config.rules.locations, names), source)

    async def _vocabulary_loop(self) -> None:
        """Rebuild the vocabulary when the rules reload or a visitor's name is learned (KV keys
        names.*), and hand it to the recogniser."""
        while True:
            source, names = await self._vocabulary_source()
            if source != self._vocabulary_from:
                self._use_vocabulary(await self.clock.run_blocking(
                    build_vocabulary, self.ruleset.rules(), self.config.rules.locations, names), source)
            await self.clock.sleep(self.config.rules.poll_s)

    async def _watch_rules(self) -> None:
        while True:
            await self.clock.sleep(self.config.rules.poll_s)
            # file I/O and compiling stay off the loop (a virtual clock stands still meanwhile),
            # on our own daemon thread, not asyncio's executor that shutdown joins; each file's
            # import is bounded inside poll()
            await self.clock.run_blocking(self.ruleset.poll, worker=self.rule_reloader)

    async def _select_loop(self) -> None:
        """One event at a time. An event whose handling fails is logged and answered with
        the error; the loop goes on with the next (a bad event must not cost the others)."""
        while True:
            event, reply = await self.events.get()
            try:
                record = await self.selector.handle(event)
            except asyncio.CancelledError:
                if reply is not None and not reply.done():
                    reply.set_exception(RuntimeError("the daemon is shutting down"))
                raise
            except Exception as exc:  # noqa: BLE001 - counted, logged, answered
                self.event_failures += 1
                log.exception("%s event failed", event.kind)
                if reply is not None and not reply.done():
                    reply.set_exception(exc)
                continue
            if reply is not None and not reply.done():
                reply.set_result(record)

    async def _idle_loop(self) -> None:
        """Nobody spoke for idle_s: an idle event. While the robot still performs, wait for it
        to finish (a busy performer is not idleness, and waiting must not spin the loop)."""
        idle_s = self.config.rules.idle_s
        while True:
            await self.clock.sleep_until(self.last_event_s + idle_s)
            if self.clock.now() - self.last_event_s < idle_s:
                continue  # something happened meanwhile: sleep until its idle deadline
            if self.performer.busy():
                await self.performer.wait_idle()
                continue
            self.submit(Event("idle", self.clock.now(), people=self.presence.snapshot()))

    async def _snapshot_loop(self) -> None:
        """Memory backend with a snapshot file: flush changes every few seconds, atomically,
        so a crash loses at most that much (close() writes the final state)."""
        backend = self.kv.backend
        if getattr(backend, "snapshot_path", None) is None:
            return
        while True:
            await self.clock.sleep(SNAPSHOT_INTERVAL_S)
            if backend.dirty:
                text = backend.snapshot_text()  # copied on the loop, written off it
                await self.clock.run_blocking(backend.save_snapshot, text)

    def submit(self, event: Event, reply: asyncio.Future | None = None) -> bool:
        """Queue `event` for the selector; False (counted, logged) when the queue is full.
        The event notes whether the robot was performing when it came (thesis 6.1's alpha)."""
        if event.heard_s is None:
            event.heard_s = self.clock.now()
        if event.robot_busy is None:   # performing, or answers still to come before this one
            event.robot_busy = (self.performer.busy() or self.speech.speaking() or not self.events.empty()
                                or (self.selector is not None and self.selector.handling))
        try:
            self.events.put_nowait((event, reply))
        except asyncio.QueueFull:
            self.events_refused += 1
            log.warning("%s event refused: %d events are already waiting", event.kind,
                        self.events.qsize())
            return False
        self.last_event_s = self.clock.now()
        if event.kind == "utterance":
            if event.speaker is not None:
                self.presence.spoke(event.speaker.id)
            self.stream.publish("utterance", utterance_data(event))
        return True

    def _log_unanswered(self) -> None:
        """At shutdown, every utterance still waiting for the selector gets its record (not
        answered), so a log holds every utterance heard (rmdb report's residence and counts)."""
        while not self.events.empty():
            event, reply = self.events.get_nowait()
            if event.kind == "utterance":
                self.selector.unanswered(event, "shutdown")
            if reply is not None and not reply.done():
                reply.set_exception(RuntimeError("the daemon is shutting down"))

    def _stream_record(self, record: dict) -> None:
        """Every interaction record onto the stream, a rule selection also as `rule`."""
        self.stream.publish("interaction", record)
        rule = rule_data(record)
        if rule is not None:
            self.stream.publish("rule", rule)

    def _on_signal(self, sig) -> None:
        self._signals += 1
        log.info("received %s", signal.Signals(sig).name)
        self._shutdown.set()

    async def _second_signal(self) -> None:
        while self._signals < 2:
            await asyncio.sleep(0.05)

    # ---- the public API (control handlers, demo, benches and tests) ------------------------------
    @property
    def people(self) -> dict[str, Person]:
        """Everyone present, by id (a copy)."""
        return dict(self.presence.people)

    @property
    def current_speaker(self) -> str | None:
        """Whoever the camera sees speaking."""
        return self.presence.current_speaker

    def subscribe(self, callback) -> Callable[[], None]:
        """callback(record) for every interaction record written from now on (presence,
        utterances, arrivals, ...); returns the call that unsubscribes."""
        return self.interaction_log.subscribe(callback)

    def watch(self, topics=None, rate_hz: float = DEFAULT_RATE_HZ, queue_len: int = DEFAULT_QUEUE_LEN,
              on_close=None):
        """A state-stream Subscription (state_stream.py): `async for msg in sub`, `sub.close()`."""
        return self.stream.subscribe(topics, rate_hz, queue_len, on_close)

    def metrics_text(self) -> bytes:
        """The Prometheus text format of the daemon's metrics (metrics.py); the Content-Type
        is `self.metrics.content_type()`."""
        return self.metrics.text()

    def annotate(self, fields) -> None:
        """fields(record) -> extra keys written into every record (an experiment's tags)."""
        self.interaction_log.annotate(fields)

    async def hear(self, sentence: str, speaker: str | None = None, at=None,
                   wait: bool = True, ended_s: float | None = None,
                   started_s: float | None = None) -> dict:
        """An utterance as if recognised, by `speaker` (an id; "speaker" when `at` is given
        without one), who is at `at` ([x, y, z] m: arrives or moves there first). Returns the
        interaction record, or {"queued": True} without waiting for it. ended_s/started_s:
        clock times the person stopped/started speaking (default: now; a recogniser hears
        an utterance after its end, so a simulated one passes its own)."""
        sentence = wire.text_field({"sentence": sentence}, "sentence")
        sid = speaker or "speaker"
        if at is not None:
            await self.presence.person_at(sid, wire.position_m(at, "speaker_at"))
        person = self.presence.known(sid)   # one who left meanwhile: the selector drops it
        ended_s = self.clock.now() if ended_s is None else ended_s
        c0 = time.thread_time()
        keywords = self.keywords(sentence)
        await self.clock.charge(time.thread_time() - c0)
        event = Event("utterance", ended_s, sentence=sentence, keywords=keywords,
                      speaker=person, people=self.presence.snapshot(), start_s=started_s)
        reply = asyncio.get_running_loop().create_future() if wait else None
        if not self.submit(event, reply):
            raise RequestError("busy", f"{self.events.qsize()} events are waiting for the "
                                       "selector; utterance not queued, try again")
        return {"queued": True} if reply is None else await reply

    async def person_at(self, pid: str, position_m) -> bool:
        """`pid` is at `position_m` ([x, y, z] m): arrives (logged, greeted) or moves. True
        when it arrived."""
        return await self.presence.person_at(pid, wire.position_m(position_m, "at"))

    async def leave(self, pid: str) -> bool:
        """`pid` left (logged); True if it was there."""
        return await self.presence.leave(pid)

    async def gesture(self, name: str, params: dict | None = None, layer: str | None = None,
                      wait: bool = False) -> dict:
        """Synthesise `name` (off the loop) and play it on `layer` (its own by default); with
        `wait`, return once it ended, with its outcome."""
        layer = layer or self.library.layer_of(name)
        try:
            if self.driver.state == "fault":  # refuse before synthesising: play() would too
                raise DriverFaultError(f"driver fault ({self.driver.health().last_error}): "
                                       f"holding; {name} refused until the driver reconnects")
            traj = await self.clock.run_blocking(self.library.synthesize, name, params or {})
            previous = self.executor.current()["layers"].get(layer)
            handle = self.executor.play(traj, layer, resume=True)  # an operator's request
        except DriverFaultError as exc:
            raise RequestError("driver_fault", str(exc)) from None
        result = {"gesture": traj.name, "layer": layer, "params": traj.params,
                  "duration_s": traj.duration_s + traj.approach_s, "replaces": previous,
                  "queued": handle.started_tick is None}
        if wait:
            result["outcome"] = await handle.wait()
        return result

    def gestures(self) -> dict:
        return {"gestures": [self.library.info(n) for n in self.library.names()],
                "rejected": self.library.rejected}

    async def say(self, sentence: str, emotion: str = "NORMAL") -> dict:
        """Speak now with the emotion's face (NORMAL|SAD|ANGRY|JOYFUL|HAPPY); interrupts
        whatever is being said (barge-in)."""
        sentence = wire.text_field({"sentence": sentence}, "sentence")
        name = emotion.upper()
        if name not in Emotion.__members__:
            raise RequestError("bad_params", f"'emotion' must be one of {', '.join(Emotion.__members__)}")
        perf = await self.performer.perform(Interaction([], sentence, Emotion[name]), None)
        return {"speech_start_s": perf.speech_start_s, "errors": perf.errors}

    def stop(self, reason: str = "stop command") -> None:
        """Immediate safe hold at the commanded pose; it sticks (rules cannot lift it) until
        an operator resumes (`resume`, or `gesture`)."""
        self.executor.stop(reason, operator=True)

    def resume(self) -> bool:
        """An operator lifts a hold; False when there was none. RequestError driver_fault
        while the driver is faulted."""
        try:
            return self.executor.resume()
        except DriverFaultError as exc:
            raise RequestError("driver_fault", str(exc)) from None

    def shutdown(self) -> None:
        """Ease to neutral and end run() (as one SIGTERM does)."""
        self._signals = max(self._signals, 1)
        self._shutdown.set()

    def rules_status(self) -> dict:
        return {"rules": [n for n in (r.__class__.__name__ for r in self.ruleset.rules())],
                "errors": {str(k): v for k, v in self.ruleset.errors.items()},
                "generation": self.ruleset.generation,
                "budget": self.rule_guard.status()}

    def status(self) -> dict:
        driver = self.driver.health().as_dict()
        driver["measured"] = self._measured()
        executor = self.executor.status()
        executor["commanded"] = pose_summary(self.robot, self.executor.position)
        return {
            "rules": {"loaded": len(self.ruleset.rules()), "errors": len(self.ruleset.errors),
                      "interactions": self.selector.count if self.selector else 0,
                      "rule_errors": self.selector.rule_errors if self.selector else 0,
                      "overruns": self.rule_guard.overruns,
                      "disabled": self.rule_guard.status()["disabled"]},
            "restarts": dict(self.restarts),
            "events": {"waiting": self.events.qsize(), "refused": self.events_refused,
                       "failed": self.event_failures},
            "watchdog": {"systemd": self.notifier.enabled, "tick_stalls": self.tick_stalls},
            "pid": os.getpid(),
            "uptime_s": time.monotonic() - self.started_s,
            "config": str(self.config.path),
            "driver": driver,
            "executor": executor,
            "planner": self.planner_choice,
            "scheduling": self.scheduling.status(),
            "gestures": len(self.library.names()),
            "control": {"requests": self.control.requests, "errors": self.control.errors,
                        "watching": self.control.streams, "watch_dropped": self.control.streams_dropped},
            "stream": self.stream.status(),
            "recording": self.recorder.status() if self.recorder is not None else None,
            "console": self.console.status() if self.console is not None else None,
            "rss_mb": rss_mb(),
            "interaction_log": self.interaction_log.status(),
            "clock": "virtual" if isinstance(self.clock, VirtualClock) else "real",
            "sensors": {
                "camera": self.camera.status() if self.camera else {"backend": self.config.camera.backend},
                "speech": dict({"backend": self.config.speech.backend,
                                "vocabulary": {"words": len(self.vocabulary.words),
                                               "names": sorted(self.vocabulary.names),
                                               "rules_generation": (self._vocabulary_from or (None,))[0]}},
                               **({"utterances": self.listener.utterances,
                                   "dropped_blocks": self.listener.dropped_blocks,
                                   "gated_blocks": self.listener.gated_blocks,
                                   "keyword_latency_p95_s": self.listener.latency_p95_s()}
                                  if self.listener else {})),
                "people": len(self.presence.people), "speaker": self.presence.current_speaker,
            },
        }

    def _measured(self) -> dict | None:
        """The driver's measured frame by part, where it reports one (None otherwise)."""
        frame = measured_frame(self.driver, self.executor.position.shape)
        return None if frame is None else pose_summary(self.robot, frame)


def pose_summary(robot, frame) -> dict[str, list[float]]:
    """A 42-vector as {part: [values rounded to 1e-3]} (small enough for `rmdb status`)."""
    out: dict[str, list[float]] = {}
    for channel, value in zip(robot.channels, np.asarray(frame, dtype=float)):
        out.setdefault(channel.part, []).append(round(float(value), 3) if np.isfinite(value) else None)
    return out

def run_daemon(config: Config) -> int:
    return asyncio.run(Runtime(config).run())

