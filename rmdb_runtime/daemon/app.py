"""The daemon: builds every component from config and runs them in one asyncio TaskGroup.

Owned tasks: the executor's tick loop, the rule watcher (hot reload), the selector loop
(events -> rules -> performer), the idle timer, and the virtual clock's pump when the clock
is virtual; the control socket serves beside them. A component that crashes is logged and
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

import numpy as np

from ..drivers import make_driver

from ..clock import VirtualClock, make_clock
from ..config import Config
from .. import wire
from .control import ControlServer, RequestError
from .dialogue import make_speech
from ..errors import DriverFaultError
from .executor import Executor
from ..motiondb.library import library_from_config
from .interaction_log import InteractionLog
from ..interaction.keywords import extract_keywords
from ..kv import KVError, open_store
from .performer import Performer
from ..motion.planning.transition import TransitionPlanner
from ..robot import load_description
from ..robot.collision import SelfCollisionChecker
from ..bounded import BoundedWorker
from ..interaction.budget import RuleGuard
from ..interaction.rules import Person, RuleSet
from .sdnotify import SystemdNotifier
from .selector import Event, Selector

log = logging.getLogger("rmdb.runtime")

SNAPSHOT_INTERVAL_S = 5.0
PEOPLE_MOVE_M = 0.1   # a tracked person moving further than this is republished
GAZE_TRACK_NAME = "GAZE_TRACK"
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
    def __init__(self, config: Config):
        self.config = config
        self.robot = load_description(config.robot_description)
        self.clock = make_clock(config.clock)
        self.driver = make_driver(config.driver_name, self.robot, config.driver, clock=self.clock,
                                  rate_hz=config.executor.rate_hz)
        if isinstance(self.clock, VirtualClock) and config.executor.planner in ("thread", "process"):
            config.executor.planner = "inline"  # simulated time: plans take zero time, deterministically
        self.checker = SelfCollisionChecker(self.robot)
        self.checker.warm_up()
        planner = TransitionPlanner(self.robot, self.checker, config.executor.rate_hz, config.transition)
        remote = None
        if config.executor.planner == "process":
            from .planners import ProcessPlanner

            remote = ProcessPlanner(config.robot_description, config.executor.rate_hz, config.transition)
            remote.warm_up()
        self.executor = Executor(self.robot, self.driver, self.clock, config.executor, planner, remote)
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
        self.people: dict[str, Person] = {}
        self.current_speaker: str | None = None   # id of whoever the camera sees speaking
        self.last_speaker: str | None = None      # id of whoever spoke last (utterance events)
        self.listener = None
        self.camera = None
        self.events: asyncio.Queue = asyncio.Queue(maxsize=EVENT_QUEUE_MAX)
        self.events_refused = 0
        self.last_event_s = self.clock.now()
        self.restarts: dict[str, int] = {}
        self.control = ControlServer(config.control.socket_path, {
            "ping": self._ping,
            "status": self._status,
            "gesture": self._gesture,
            "gestures": self._gestures,
            "stop": self._stop,
            "shutdown": self._shutdown_cmd,
            "hear": self._hear,
            "person": self._person,
            "say": self._say,
            "rules": self._rules_status,
        }, config.control.max_line_bytes, idle_timeout_s=config.control.idle_timeout_s)
        self.clock_speed = 1.0  # virtual clock only: how much faster than real time
        self.started_s = time.monotonic()
        self._shutdown = asyncio.Event()
        self._signals = 0
        self.notifier = SystemdNotifier()
        self.tick_stalls = 0  # watchdog periods in which the executor did not tick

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
                                 self.config.rules.fallback_sentence, self.rule_guard)
        self.driver.open()
        self.driver.warm_up()  # numba kernels compile (or load from cache) before the first tick
        # everything built so far lives as long as the daemon: keep it out of the collector's
        # full passes, which otherwise scan it all inside some unlucky tick
        gc.collect()
        gc.freeze()
        try:
            await self.control.start()
            async with asyncio.TaskGroup() as tg:
                tasks = [tg.create_task(self._supervise("executor", self.executor.run), name="executor"),
                         tg.create_task(self._supervise("watchdog", self._watchdog_loop), name="watchdog"),
                         tg.create_task(self._supervise("rule-watcher", self._watch_rules), name="rules"),
                         tg.create_task(self._supervise("selector", self._select_loop), name="selector"),
                         tg.create_task(self._supervise("idle-timer", self._idle_loop), name="idle"),
                         tg.create_task(self._supervise("kv-snapshot", self._snapshot_loop), name="kv")]
                if isinstance(self.clock, VirtualClock):
                    tasks.append(tg.create_task(self.clock.run(speed=self.clock_speed), name="virtual-clock"))
                if self.config.gaze.track_speaker:
                    tasks.append(tg.create_task(self._supervise("gaze", self._gaze_loop), name="gaze"))
                if self.config.camera.backend == "opencv":
                    tasks.append(tg.create_task(self._supervise("camera", self._camera_loop), name="camera"))
                if self.config.speech.backend != "text":
                    tasks.append(tg.create_task(self._supervise("speech", self._speech_loop), name="speech"))
                log.info("ready: driver %s, %d gestures, control socket %s",
                         self.config.driver_name, len(self.library.names()), self.control.path)
                self.notifier.notify("READY=1")
                await self._shutdown.wait()
                self.notifier.notify("STOPPING=1")
                await self.control.close()  # no new commands while we ease out
                for t in tasks:  # rules, selector, idle: nothing new starts from here
                    if t.get_name() in ("rules", "selector", "idle"):
                        t.cancel()
                self.performer.interrupt()
                if self._signals < 2:
                    log.info("shutting down: easing to the neutral pose")
                    ease = asyncio.ensure_future(self.executor.ease_to_neutral())
                    stop = asyncio.ensure_future(self._second_signal())
                    await asyncio.wait({ease, stop}, return_when=asyncio.FIRST_COMPLETED)
                    stop.cancel()
                    if not ease.done():
                        ease.cancel()
                        self.executor.stop("second signal during shutdown")
                for t in tasks:
                    t.cancel()
        finally:
            await self.control.close()
            self.driver.close()
            self.executor.close()
            await self.kv.close()
            self.interaction_log.close()
            for sig in (signal.SIGTERM, signal.SIGINT):
                loop.remove_signal_handler(sig)
        s = self.executor.status()
        log.info("stopped after %d ticks (%d missed, %d clamped)", s["ticks"], s["missed"],
                 s["clamped_ticks"])
        return 0

    async def _supervise(self, name: str, factory) -> None:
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

    async def _gaze_loop(self) -> None:
        """The gaze layer follows the speaker (appendix B): on a new speaker, or when ours is
        the gaze playing and the speaker moved by more than min_change_rad. A rule's own GAZE
        (idle looks, greetings) is left alone until the speaker changes. Gestures that use
        the neck override it on the gesture layer and hand it back when they end."""
        from ..motion.gaze import eyes_of, gaze_angles, gaze_channel_values
        from ..motion.trajectory import Trajectory

        gc = self.config.gaze
        eyes = eyes_of(self.robot)
        names = ["neck_yaw", "neck_pitch", "eye_yaw_l", "eye_yaw_r", "eye_pitch"]
        channels = self.robot.indices(names)
        last_id, last_angles = None, None
        while True:
            await self.clock.sleep(gc.update_s)
            sid = self.current_speaker or self.last_speaker
            person = self.people.get(sid) if sid else None
            if person is None:
                continue
            g = gaze_angles(np.asarray(person.position_m), eyes, gc.alpha)
            angles = np.array([g.gaze_yaw, g.gaze_pitch])
            ours = self.executor.current()["layers"].get("gaze") == GAZE_TRACK_NAME
            if sid == last_id and (not ours or np.abs(angles - last_angles).max() < gc.min_change_rad):
                continue
            values = gaze_channel_values(self.robot, g)
            traj = Trajectory(GAZE_TRACK_NAME, channels, np.array([[values[n] for n in names]]),
                              self.config.executor.rate_hz, hold_end=True, approach_s=gc.approach_s,
                              params={"speaker": sid, "phi": g.gaze_yaw, "theta": g.gaze_pitch})
            try:
                self.executor.play(traj, "gaze")
            except DriverFaultError:
                continue  # holding until the driver reconnects; follow the speaker after that
            last_id, last_angles = sid, angles

    async def _speech_loop(self) -> None:
        """Microphone -> recogniser thread -> utterance events (speech.backend != text)."""
        from ..sensors.listener import SpeechListener
        from ..sensors.speech import EndpointConfig, make_recognizer

        sc = self.config.speech
        recognizer = await self.clock.run_blocking(make_recognizer, sc.backend, sc.vosk_model,
                                                   EndpointConfig(sc.vad_window_s, sc.vad_ratio, sc.vad_mode))
        self.listener = SpeechListener(recognizer, self._on_utterance, sc.device)
        log.info("listening: %s on %s", sc.backend, sc.device or "the default microphone")
        await self.listener.run()
        log.info("speech source ended (%d utterances)", self.listener.utterances)

    async def _camera_loop(self) -> None:
        """Camera -> speaker detector thread -> people, speaker, arrivals (camera.backend opencv)."""
        from ..sensors.camera import CameraWatcher

        self.camera = CameraWatcher(self.config.camera, self._on_detection)
        log.info("camera: %s", self.config.camera.source)
        await self.camera.run()

    def _on_detection(self, det) -> None:
        """Tracked faces become people (stable ids); a new id is an arrival; the face at a
        microphone is the speaker. The KV store hears of changes, not of every frame."""
        seen = {t.id: Person(t.id, tuple(float(c) for c in t.position_m)) for t in det.people}
        camera_ids = {pid for pid in self.people if pid.startswith("person")}
        gone = camera_ids - set(seen)
        new = [p for pid, p in seen.items() if pid not in self.people]
        moved = any(np.linalg.norm(np.subtract(p.position_m, self.people[pid].position_m)) > PEOPLE_MOVE_M
                    for pid, p in seen.items() if pid in self.people)
        for pid in gone:
            self.people.pop(pid, None)
            self._log_presence(pid, "leave")
        self.people.update(seen)
        speaker_changed = det.speaker != self.current_speaker
        self.current_speaker = det.speaker
        for person in new:
            self._log_presence(person.id, "arrive")
            self.submit(Event("arrival", self.clock.now(), people=tuple(self.people.values()),
                              newcomer=person, speaker=person))
        if speaker_changed and det.speaker in self.people:   # rules may react: events = ("speaker",)
            self.submit(Event("speaker", self.clock.now(), people=tuple(self.people.values()),
                              speaker=self.people[det.speaker]))
        if new or gone or moved or speaker_changed:
            asyncio.ensure_future(self._publish_people())

    def _on_utterance(self, utt, stream_t0: float) -> None:
        """A recognised utterance becomes an event dated at its end-of-utterance mark."""
        latency_s = max(0.0, time.monotonic() - (stream_t0 + utt.end_s))
        speaker = self.people.get(self.current_speaker) if self.current_speaker else None
        log.info("heard %r (%.0f ms after its end)", utt.text, 1e3 * latency_s)
        event = Event("utterance", self.clock.now() - latency_s, sentence=utt.text,
                      keywords=extract_keywords(utt.text, self.config.rules.language, utt.confidences,
                                                self.config.speech.names, self.config.rules.stopwords_file),
                      speaker=speaker, people=tuple(self.people.values()))
        self.submit(event)

    async def _watch_rules(self) -> None:
        while True:
            await self.clock.sleep(self.config.rules.poll_s)
            # file I/O and compiling stay off the loop (a virtual clock stands still meanwhile),
            # on our own daemon thread, not asyncio's executor that shutdown joins; each file's
            # import is bounded inside poll()
            await self.clock.run_blocking(self.ruleset.poll, worker=self.rule_reloader)

    async def _select_loop(self) -> None:
        while True:
            event, reply = await self.events.get()
            try:
                record = await self.selector.handle(event)
            except BaseException as exc:
                if reply is not None and not reply.done():
                    reply.set_exception(exc if isinstance(exc, Exception) else RuntimeError("cancelled"))
                raise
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
            self.submit(Event("idle", self.clock.now(), people=tuple(self.people.values())))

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
        """Queue `event` for the selector; False (counted, logged) when the queue is full."""
        try:
            self.events.put_nowait((event, reply))
        except asyncio.QueueFull:
            self.events_refused += 1
            log.warning("%s event refused: %d events are already waiting", event.kind,
                        self.events.qsize())
            return False
        self.last_event_s = self.clock.now()
        if event.kind == "utterance" and event.speaker is not None:
            self.last_speaker = event.speaker.id
        return True

    def _on_signal(self, sig) -> None:
        self._signals += 1
        log.info("received %s", signal.Signals(sig).name)
        self._shutdown.set()

    async def _second_signal(self) -> None:
        while self._signals < 2:
            await asyncio.sleep(0.05)

    # ---- control commands ------------------------------------------------------------------
    async def _ping(self, args: dict) -> dict:
        return {"pid": os.getpid()}

    async def _status(self, args: dict) -> dict:
        return {
            "rules": {"loaded": len(self.ruleset.rules()), "errors": len(self.ruleset.errors),
                      "interactions": self.selector.count if self.selector else 0,
                      "rule_errors": self.selector.rule_errors if self.selector else 0,
                      "overruns": self.rule_guard.overruns,
                      "disabled": self.rule_guard.status()["disabled"]},
            "restarts": dict(self.restarts),
            "events": {"waiting": self.events.qsize(), "refused": self.events_refused},
            "watchdog": {"systemd": self.notifier.enabled, "tick_stalls": self.tick_stalls},
            "pid": os.getpid(),
            "uptime_s": time.monotonic() - self.started_s,
            "config": str(self.config.path),
            "driver": self.driver.health().as_dict(),
            "executor": self.executor.status(),
            "gestures": len(self.library.names()),
            "control": {"requests": self.control.requests, "errors": self.control.errors},
            "rss_mb": rss_mb(),
            "interaction_log": self.interaction_log.status(),
            "clock": "virtual" if isinstance(self.clock, VirtualClock) else "real",
            "sensors": {
                "camera": self.camera.status() if self.camera else {"backend": self.config.camera.backend},
                "speech": ({"backend": self.config.speech.backend, "utterances": self.listener.utterances,
                            "dropped_blocks": self.listener.dropped_blocks} if self.listener
                           else {"backend": self.config.speech.backend}),
                "people": len(self.people), "speaker": self.current_speaker,
            },
        }

    async def _gestures(self, args: dict) -> dict:
        return {"gestures": [self.library.info(n) for n in self.library.names()],
                "rejected": self.library.rejected}

    async def _gesture(self, args: dict) -> dict:
        name = wire.name_field(args, "name")
        params = wire.gesture_params(args.get("params"))
        layer = wire.name_field(args, "layer", required=False) or self.library.layer_of(name)
        wait = wire.flag_field(args, "wait", False)
        try:
            if self.driver.state == "fault":  # refuse before synthesising: play() would too
                raise DriverFaultError(f"driver fault ({self.driver.health().last_error}): "
                                       f"holding; {name} refused until the driver reconnects")
            # synthesis off the loop: the executor keeps ticking meanwhile
            traj = await self.clock.run_blocking(self.library.synthesize, name, params)
            previous = self.executor.current()["layers"].get(layer)
            handle = self.executor.play(traj, layer)
        except DriverFaultError as exc:
            raise RequestError("driver_fault", str(exc)) from None
        result = {"gesture": traj.name, "layer": layer, "params": traj.params,
                  "duration_s": traj.duration_s + traj.approach_s, "replaces": previous,
                  "queued": handle.started_tick is None}
        if wait:
            result["outcome"] = await handle.wait()
        return result

    async def _hear(self, args: dict) -> dict:
        """An utterance as if recognised: {"sentence": str, "speaker_at": [x, y, z], "speaker": id}."""
        sentence = wire.text_field(args, "sentence")
        speaker = None
        at = args.get("speaker_at")
        sid = wire.name_field(args, "speaker", default="speaker")
        wait = wire.flag_field(args, "wait", True)
        if at is not None:
            speaker = Person(sid, wire.position_m(at, "speaker_at"))
            new = sid not in self.people
            self.people[sid] = speaker
            if new:
                await self._publish_people()
        elif sid in self.people:
            speaker = self.people[sid]
        event = Event("utterance", self.clock.now(), sentence=sentence,
                      keywords=extract_keywords(sentence, self.config.rules.language,
                                                names=self.config.speech.names,
                                                stopwords_file=self.config.rules.stopwords_file),
                      speaker=speaker, people=tuple(self.people.values()))
        reply = asyncio.get_running_loop().create_future() if wait else None
        if not self.submit(event, reply):
            raise RequestError("busy", f"{self.events.qsize()} events are waiting for the "
                                       "selector; utterance not queued, try again")
        return {"queued": True} if reply is None else await reply

    async def _say(self, args: dict) -> dict:
        """{"sentence": str, "emotion": "NORMAL|SAD|ANGRY|JOYFUL|HAPPY"}: speak now, with the
        emotion's face; interrupts whatever is being said (barge-in)."""
        from ..interaction.rules import Emotion, Interaction

        sentence = wire.text_field(args, "sentence")
        name = wire.name_field(args, "emotion", default="NORMAL").upper()
        if name not in Emotion.__members__:
            raise RequestError("bad_params", f"'emotion' must be one of {', '.join(Emotion.__members__)}")
        perf = await self.performer.perform(Interaction([], sentence, Emotion[name]), None)
        return {"speech_start_s": perf.speech_start_s, "errors": perf.errors}

    async def _person(self, args: dict) -> dict:
        """{"id": str, "at": [x, y, z]} arrives or moves; {"id": str, "leave": true} leaves."""
        pid = wire.name_field(args, "id")
        if wire.flag_field(args, "leave", False):
            if self.people.pop(pid, None) is not None:
                self._log_presence(pid, "leave")
            await self._publish_people()
            return {"people": len(self.people)}
        person = Person(pid, wire.position_m(args.get("at"), "at"))
        arrived = pid not in self.people
        self.people[pid] = person
        await self._publish_people()
        if arrived:
            self._log_presence(pid, "arrive")
            self.submit(Event("arrival", self.clock.now(), people=tuple(self.people.values()),
                              newcomer=person, speaker=person))
        return {"people": len(self.people), "arrived": arrived}

    def _log_presence(self, pid: str, action: str) -> None:
        """Arrivals and departures go to the interaction log too: `rmdb report` computes
        subjects, speaker ratio and residence time from them (thesis 6.2)."""
        self.interaction_log.write({"event": "presence", "person": pid, "action": action,
                                    "t_s": self.clock.now()})

    async def _publish_people(self) -> None:
        try:
            await self.kv.set_json("people", [{"id": p.id, "position_m": list(p.position_m)}
                                             for p in self.people.values()])
            await self.kv.set("speaker", self.current_speaker or "")
        except KVError as exc:
            log.error("people not published: %s", exc)

    async def _rules_status(self, args: dict) -> dict:
        return {"rules": [n for n in (r.__class__.__name__ for r in self.ruleset.rules())],
                "errors": {str(k): v for k, v in self.ruleset.errors.items()},
                "generation": self.ruleset.generation,
                "budget": self.rule_guard.status()}

    async def _stop(self, args: dict) -> dict:
        self.executor.stop("stop command")
        return {"holding": True}

    async def _shutdown_cmd(self, args: dict) -> dict:
        self._signals = max(self._signals, 1)
        self._shutdown.set()
        return {"shutting_down": True}


def run_daemon(config: Config) -> int:
    return asyncio.run(Runtime(config).run())

