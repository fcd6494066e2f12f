"""The performer: turns an Interaction into motion, face and speech (thesis 5.3.3-5.3.4).

Gestures are synthesised off the loop (worker thread) and played one after another on the
gesture layer; GAZE goes to the gaze layer beside them. A new interaction interrupts the
running one at once: its remaining gestures are dropped, speech is cut, and the executor
hands the motion over smoothly (the transition planner: eq. 3.11-3.12 blend, quintic or RRT).

Parameter values may refer to the speaker: SPEAKER expands to x, y, z (and phi, theta when
the gesture takes a face direction), SPEAKER_DIRECTION to phi, theta; an (x, y, z) tuple is
a target location. Values are clamped into the gesture's declared ranges. With
`parametric: false` (the thesis' NP systems) every gesture plays with its default parameters;
with `interruptible: false` (UI systems) a new interaction waits until the current one's
gestures and speech have ended.
"""

from __future__ import annotations

import asyncio
import functools
import logging
from dataclasses import dataclass, field

from . import dialogue
from .dialogue import FACE_INLINE_MAX_FRAMES, bounded_sentence, face_trajectory
from ..errors import GestureError
from ..interaction.rules import SPEAKER, SPEAKER_DIRECTION, Emotion, Gesture, Interaction, Person, location_to_angle

log = logging.getLogger("rmdb.performer")

SPEECH_POLL_S = 0.05   # UI systems: how often to look whether the sentence has ended


@dataclass
class Performance:
    """Timings of one interaction, for the interaction log (clock seconds)."""

    interrupted: bool                # the robot cut its running interaction short
    overlapped: bool = False         # the request came while the robot was still performing
                                     # (the thesis' alpha communications, 6.1), in any system
    gestures: list[dict] = field(default_factory=list)
    first_setpoint_s: float | None = None
    speech_start_s: float | None = None
    errors: list[str] = field(default_factory=list)


def resolve_params(g: Gesture, info: dict, speaker: Person | None) -> dict:
    declared = info["parameters"]
    out: dict = {}
    for key, value in g.params.items():
        if isinstance(value, str) and value == SPEAKER_DIRECTION:
            if speaker is not None:
                out["phi"], out["theta"] = location_to_angle(speaker.position_m)
        elif (isinstance(value, str) and value == SPEAKER) or \
                (isinstance(value, (tuple, list)) and len(value) == 3):
            if isinstance(value, str):   # no speaker seen (no camera): the gesture's defaults
                pos = speaker.position_m if speaker is not None else None
            else:
                pos = value
            if pos is None:
                continue
            out.update(zip(("x", "y", "z"), (float(v) for v in pos)))
            phi, theta = location_to_angle(pos)
            out.setdefault("phi", phi)
            out.setdefault("theta", theta)
        else:
            out[key] = value
    resolved = {}
    for key, value in out.items():
        spec = declared.get(key)
        if spec is None:
            continue  # derived values the gesture does not take (GAZE has no x, y, z)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = min(max(value, spec["min"]), spec["max"])
        resolved[key] = value
    return resolved


def _not_played(perf: Performance, entries: list[dict], why: str) -> None:
    """`entries` will not play (the first was refused, the rest would be too: a hold or a
    fault refuses every gesture): marked in the record and named in its errors, so a reply
    never shows them as if played."""
    for entry in entries:
        entry.update(played=False, not_played=why)
        perf.errors.append(f"{entry['name']}: not played ({why})")


class Performer:
    def __init__(self, executor, library, speech, clock, parametric: bool = True,
                 interruptible: bool = True):
        self.executor = executor
        self.interruptible = interruptible
        self.library = library
        self.speech = speech
        self.clock = clock
        self.parametric = parametric
        self._current: asyncio.Task | None = None
        self._handles: list = []
        dialogue.warm_up()   # before the first tick, not inside the first sentence

    def busy(self) -> bool:
        return self._current is not None and not self._current.done()

    async def wait_idle(self) -> None:
        """Return once no interaction's gestures are playing (at once when none is)."""
        while self.busy():
            await asyncio.wait({self._current})

    async def wait_turn(self) -> None:
        """Return once a new interaction may start: at once when interruptible; in the
        thesis' UI systems once the current one's gestures and speech have ended."""
        if self.interruptible:
            return
        while self.busy() or self.speech.speaking():
            if self.busy():
                await asyncio.wait({self._current})
            else:
                await self.clock.sleep(SPEECH_POLL_S)

    async def perform(self, interaction: Interaction, speaker: Person | None) -> Performance:
        """Start `interaction` now; returns once its first gesture has its first setpoint and
        speech has started (the rest plays on in the background)."""
        overlapped = self.busy() or self.speech.speaking()
        await self.wait_turn()   # UI: a new interaction waits for the current one to end
        interrupted = self.busy() or self.speech.speaking()
        await self._end_motion()   # speech is cut when the new sentence starts (or below)
        perf = Performance(interrupted=interrupted, overlapped=overlapped)
        plans = []
        for g in interaction.gestures:
            try:
                info = self.library.info(g.name)
                params = resolve_params(g, info, speaker) if self.parametric else {}
                plans.append((g.name, info["layer"], params))
            except Exception as exc:  # noqa: BLE001 - an unknown gesture must not stop the rest
                perf.errors.append(f"{g.name}: {exc}")
                log.error("interaction gesture %s skipped: %s", g.name, exc)
        perf.gestures = [{"name": n, "layer": layer, "params": dict(params)} for n, layer, params in plans]
        started = asyncio.get_running_loop().create_future()
        self._current = asyncio.get_running_loop().create_task(
            self._run(plans, perf, started), name="performer-interaction")
        emotion = Emotion(interaction.emotion)
        prepared = None
        if interaction.sentence:   # synthesised while the first gesture is being synthesised
            try:
                prepared = await self.speech.prepare(bounded_sentence(interaction.sentence), emotion)
            except Exception as exc:  # noqa: BLE001 - a voice that fails must not stop the motion
                perf.errors.append(f"speech: {exc}")
                log.error("speech failed: %s", exc)
        face = await self._face(emotion, prepared.mouth if prepared is not None else None)
        try:
            self.executor.play(face, "face")
        except GestureError as exc:  # a faulted driver refuses motion; the voice still answers
            perf.errors.append(f"face: {exc}")
        if prepared is not None:
            perf.speech_start_s = self.speech.start(prepared)   # cuts the old sentence: barge-in
        else:
            self.speech.cancel()
        await asyncio.shield(started)
        return perf

    async def _face(self, emotion: Emotion, mouth):
        """The face for this sentence; a long mouth's face is built in a worker thread (it is
        O(frames) of numpy, ~1 ms per 10,000 frames) so the executor keeps ticking."""
        build = functools.partial(face_trajectory, self.executor.robot, emotion,
                                  self.executor.config.rate_hz, mouth=mouth,
                                  current=self.executor.position.copy())
        if mouth is not None and len(mouth) > FACE_INLINE_MAX_FRAMES:
            return await self.clock.run_blocking(build)
        return build()

    def _cancel_motion(self) -> None:
        if self._current is not None and not self._current.done():
            self._current.cancel()

    async def _end_motion(self) -> None:
        """Cancel the current interaction's task and wait until it has ended."""
        task = self._current
        self._cancel_motion()
        if task is not None:
            await asyncio.gather(task, return_exceptions=True)
            if self._current is task:   # a concurrent perform() may have started its own
                self._current = None

    def interrupt(self) -> None:
        self._cancel_motion()
        self.speech.cancel()

    async def close(self) -> None:
        """Interrupt, and wait until the current interaction's task has ended (shutdown)."""
        self.speech.cancel()
        await self._end_motion()

    async def _run(self, plans, perf: Performance, started: asyncio.Future) -> None:
        try:
            for i, (entry, (name, layer, params)) in enumerate(zip(perf.gestures, plans)):
                try:
                    traj = await self.clock.run_blocking(self.library.synthesize, name, params)
                except Exception as exc:  # noqa: BLE001
                    perf.errors.append(f"{name}: {exc}")
                    log.error("gesture %s failed to synthesise: %s", name, exc)
                    entry.update(played=False, not_played=f"failed to synthesise: {exc}")
                    continue
                try:
                    handle = self.executor.play(traj, layer)
                except GestureError as exc:  # e.g. the driver is faulted: nothing moves
                    log.error("gesture %s refused: %s", name, exc)
                    _not_played(perf, perf.gestures[i:], f"refused: {exc}")
                    break
                entry.update(params=traj.params, played=True)  # with the defaults filled in
                t0 = await handle.wait_started()
                if perf.first_setpoint_s is None:
                    perf.first_setpoint_s = t0
                if not started.done():
                    started.set_result(None)
                if layer == "gesture":
                    await handle.wait()  # the next body gesture follows this one
        finally:
            if not started.done():
                started.set_result(None)
