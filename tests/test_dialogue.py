"""Speech output: espeak-ng voices per emotion, the mouth envelope, barge-in, and the face."""

import asyncio
import shutil
import wave

import numpy as np
import pytest

from rmdb_runtime.clock import MonotonicClock
from rmdb_runtime.config import load_config
from rmdb_runtime.dialogue import (
    EspeakSpeech, SilentSpeech, face_trajectory, mouth_envelope)
from rmdb_runtime.rules import Emotion
from rmdb_runtime.runtime import Runtime

from conftest import rmdb, write_config

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng not installed (.ci/run installs it)")
SENTENCE = "Hello, my name is Actroid. The bathroom is over there, on your left."


@needs_espeak
@pytest.mark.services
def test_emotions_change_the_voice_sad_is_slower_joyful_faster(tmp_path):
    async def main():
        sp = EspeakSpeech(MonotonicClock(), output="none")
        return {e: await sp.prepare(SENTENCE, e) for e in (Emotion.NORMAL, Emotion.SAD, Emotion.JOYFUL)}

    p = asyncio.run(main())
    assert p[Emotion.SAD].duration_s > p[Emotion.NORMAL].duration_s > p[Emotion.JOYFUL].duration_s
    for prep in p.values():
        assert len(prep.mouth) == pytest.approx(prep.duration_s * 30, abs=1)
        assert prep.mouth.max() == 1.0 and prep.mouth.min() == 0.0
        assert np.abs(prep.samples).max() > 1000                      # real audio, not silence


def test_mouth_envelope_closes_in_silence_and_opens_on_sound():
    rate = 16000
    t = np.arange(rate) / rate
    x = np.where((t > 0.3) & (t < 0.6), 8000 * np.sin(2 * np.pi * 200 * t), 0.0)
    env = mouth_envelope(x, rate, 30.0)
    assert len(env) == 30
    assert env[:8].max() == 0.0 and env[20:].max() == 0.0
    assert env[11:17].min() > 0.9


@needs_espeak
@pytest.mark.services
def test_barge_in_stops_speech_at_once_and_the_next_sentence_starts(tmp_path):
    async def main():
        sp = EspeakSpeech(MonotonicClock(), output="wav", wav_dir=tmp_path)
        first = await sp.prepare(SENTENCE, Emotion.NORMAL)
        t0 = sp.start(first)
        await asyncio.sleep(0.3)
        assert sp.speaking()
        second = await sp.prepare("Excuse me, yes?", Emotion.JOYFUL)
        t_cut = sp.clock.now()
        sp.cancel()
        stopped = not sp.speaking()
        t1 = sp.start(second)
        return t0, t_cut, t1, stopped, sp

    t0, t_cut, t1, stopped, sp = asyncio.run(main())
    assert stopped
    assert t1 - t_cut < 1 / 30                      # within one tick
    files = sorted(tmp_path.glob("speech-*.wav"))
    assert len(files) == 2
    with wave.open(str(files[0])) as w:
        assert w.getframerate() == 22050 and w.getnframes() > 22050


def test_face_trajectory_opens_the_mouth_with_the_envelope_and_eases_the_face(robot):
    mouth = np.array([0.0, 0.1, 0.2, 0.1, 0.0] * 6)          # slower than the mouth's limit
    current = robot.neutral
    traj = face_trajectory(robot, Emotion.JOYFUL, 30.0, approach_s=0.4, mouth=mouth, current=current)
    m = list(traj.channels).index(robot.index("mouth_open"))
    lo, hi = robot.lower[robot.index("mouth_open")], robot.upper[robot.index("mouth_open")]
    # frame 0 is where the mouth is now; the envelope follows from frame 1
    assert traj.positions[0, m] == current[robot.index("mouth_open")]
    assert np.allclose(traj.positions[1:31, m], lo + mouth * (hi - lo))
    assert traj.positions[-1, m] == lo                                   # closes at the end
    cheek = list(traj.channels).index(robot.index("cheek_l"))
    assert traj.positions[0, cheek] == pytest.approx(current[robot.index("cheek_l")])
    assert traj.positions[12:, cheek] == pytest.approx(traj.positions[-1, cheek])   # reached in 0.4 s
    assert traj.positions[-1, cheek] > current[robot.index("cheek_l")]               # joyful cheeks rise
    assert np.all(traj.positions <= robot.upper[traj.channels] + 1e-12)
    # a fast envelope is followed only as fast as the mouth may move
    fast = face_trajectory(robot, Emotion.NORMAL, 30.0, mouth=np.tile([0.0, 1.0], 15), current=current)
    steps = np.abs(np.diff(fast.positions[:, m]))
    assert steps.max() <= robot.velocity_limit[robot.index("mouth_open")] / 30.0


@needs_espeak
@pytest.mark.services
def test_the_daemon_speaks_with_espeak_and_moves_the_mouth(tmp_path):
    cfg = write_config(tmp_path, **{"tts.backend": "espeak", "tts.output": "wav", "tts.wav_dir": str(tmp_path / "wav"),
                                    "executor.planner": "inline"})

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        while rt.control.server is None:
            await asyncio.sleep(0.02)
        reply = await rt._say({"sentence": SENTENCE, "emotion": "happy"})
        mouth = []
        for _ in range(30):
            await asyncio.sleep(1 / 30)
            mouth.append(rt.executor.position[rt.robot.index("mouth_open")])
        layer = rt.executor.current()["layers"]["face"]
        rt._shutdown.set()
        assert await asyncio.wait_for(task, 60) == 0
        return reply, mouth, layer

    reply, mouth, layer = asyncio.run(main())
    assert not reply["errors"] and reply["speech_start_s"] is not None
    assert layer == "FACE_JOYFUL_SPEAKING"
    assert max(mouth) > 0.3 and min(mouth) < max(mouth) - 0.2          # it opens and closes
    assert len(list((tmp_path / "wav").glob("*.wav"))) == 1


def test_silent_speech_keeps_a_voice_timing_and_a_syllable_mouth():
    async def main():
        sp = SilentSpeech(MonotonicClock(), words_per_s=2.5)
        return await sp.prepare("one two three four five", Emotion.NORMAL)

    p = asyncio.run(main())
    assert p.duration_s == pytest.approx(2.0)
    assert len(p.mouth) == 60 and p.mouth.max() > 0.9 and p.mouth.min() < 0.1


def test_rmdb_say_talks_to_the_daemon(daemon):
    cfg, proc, tmp = daemon
    r = rmdb("--config", str(cfg), "say", "Nice to meet you", "--emotion", "happy")
    assert r.returncode == 0, r.stderr
    r = rmdb("--config", str(cfg), "say", "Nice to meet you", "--emotion", "furious")
    assert r.returncode == 2
