"""Dialogue output: speech and the face that goes with it (thesis 5.3.4).

`SilentSpeech` is the mock TTS for laptops and tests: it speaks nothing but keeps the timing
a voice would have (words per second from config), so response times and interruptions are
measured the same way. Real TTS backends (espeak-ng) plug in behind the same three calls.
Emotions set face setpoints (eyebrow, eyelid, cheek; Fig. 5.3) played on the face layer.
"""

from __future__ import annotations

import asyncio
import logging

import numpy as np

from .motion.trajectory import Trajectory
from .rules import Emotion

log = logging.getLogger("rmdb.dialogue")

# offsets from the neutral face (unit strokes) per emotion, after Fig. 5.3
FACE_OFFSETS = {
    Emotion.NORMAL: {},
    Emotion.SAD: {"brow_l": -0.3, "brow_r": -0.3, "upper_lid_l": -0.25, "upper_lid_r": -0.25,
                  "cheek_l": -0.15, "cheek_r": -0.15, "mouth_corner": -0.3},
    Emotion.JOYFUL: {"brow_l": 0.3, "brow_r": 0.3, "lower_lid_l": 0.3, "lower_lid_r": 0.3,
                     "cheek_l": 0.6, "cheek_r": 0.6, "mouth_corner": 0.5},
}


def face_trajectory(robot, emotion: Emotion, rate_hz: float, approach_s: float = 0.4) -> Trajectory:
    names = ["brow_l", "brow_r", "upper_lid_l", "upper_lid_r", "lower_lid_l", "lower_lid_r",
             "cheek_l", "cheek_r", "mouth_corner"]
    ch = robot.indices(names)
    target = robot.neutral[ch] + np.array([FACE_OFFSETS[emotion].get(n, 0.0) for n in names])
    target = np.clip(target, robot.lower[ch], robot.upper[ch])
    return Trajectory(f"FACE_{emotion.value}", ch, target[None], rate_hz, hold_end=True,
                      approach_s=approach_s)


class SilentSpeech:
    """Mock TTS: no sound, real timing. say() returns the clock time speech started."""

    def __init__(self, clock, words_per_s: float = 2.5):
        self.clock = clock
        self.words_per_s = words_per_s
        self._task: asyncio.Task | None = None
        self.spoken: list[tuple[float, str, str]] = []  # (start_s, emotion, sentence)

    def duration_s(self, sentence: str) -> float:
        return len(sentence.split()) / self.words_per_s

    async def say(self, sentence: str, emotion: Emotion) -> float:
        self.cancel()
        start = self.clock.now()
        self.spoken.append((start, emotion.value, sentence))
        log.info("says (%s): %s", emotion.value, sentence)
        self._task = asyncio.ensure_future(self.clock.sleep(self.duration_s(sentence)))
        return start

    def speaking(self) -> bool:
        return self._task is not None and not self._task.done()

    def cancel(self) -> None:
        """Cut the current sentence (an interruption); the next one starts at once."""
        if self._task is not None and not self._task.done():
            self._task.cancel()
