"""Speech output: espeak-ng voices per emotion, the mouth envelope, barge-in, and the face."""

import asyncio
import logging
import shutil
import time
import wave

import numpy as np
import pytest

from rmdb_runtime.clock import MonotonicClock
from rmdb_runtime.config import load_config
from rmdb_runtime.daemon.control import RequestError
from rmdb_runtime.daemon.dialogue import (
    MAX_SENTENCE_CHARS, EspeakSpeech, SilentSpeech, bounded_sentence, face_trajectory,
    mouth_envelope, rate_limited)
from rmdb_runtime.interaction.rules import Emotion, Interaction
from rmdb_runtime.daemon.app import Runtime

from conftest import rmdb, start_runtime, stop_runtime, wait_ready, write_config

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
        await wait_ready(rt, task)
        reply = await rt.say(SENTENCE, "happy")
        mouth = []
        for _ in range(30):
            await asyncio.sleep(1 / 30)
            mouth.append(rt.executor.position[rt.robot.index("mouth_open")])
        layer = rt.executor.current()["layers"]["face"]
        rt.shutdown()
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


def _rate_limited_python(x, max_step):
    """The pure-Python recurrence rate_limited replaced (the reference it must equal)."""
    out = np.empty_like(x)
    out[0] = x[0]
    for k in range(1, len(x)):
        out[k] = out[k - 1] + np.clip(x[k] - out[k - 1], -max_step, max_step)
    return out


def test_rate_limited_equals_the_python_recurrence_bit_for_bit_on_random_inputs():
    rng = np.random.default_rng(13)
    for trial in range(200):
        n = int(rng.integers(1, 400))
        x = rng.normal(0.0, rng.uniform(0.01, 3.0), n) + (rng.uniform(-1, 1) if trial % 2 else 0.0)
        if trial % 7 == 0:
            x[rng.integers(0, n)] = np.nan       # a NaN passes through as np.clip passes it
        step = float(rng.choice([0.0, 1e-9, rng.uniform(0.001, 0.5), 10.0]))
        assert np.array_equal(rate_limited(x, step), _rate_limited_python(x, step), equal_nan=True), trial
    assert rate_limited(np.array([]), 0.1).size == 0


def test_rate_limited_of_a_64_kb_sentence_takes_milliseconds_not_a_second():
    x = np.random.default_rng(0).uniform(size=160_000)     # ~64 KB of text at 2.5 words/s
    rate_limited(x[:2], 0.05)                               # compiled (or cached) once
    t0 = time.perf_counter()
    rate_limited(x, 0.05)
    assert time.perf_counter() - t0 < 0.02                  # the Python loop took ~0.9 s


def test_a_rule_sentence_over_the_limit_is_cut_at_a_word_with_a_logged_note(caplog):
    long = "word " * (MAX_SENTENCE_CHARS // 2)
    with caplog.at_level(logging.WARNING, "rmdb.dialogue"):
        cut = bounded_sentence(long)
    assert len(cut) <= MAX_SENTENCE_CHARS and cut.endswith("word") and long.startswith(cut)
    assert "cut to" in caplog.text and str(len(long)) in caplog.text
    assert bounded_sentence("Hello there") == "Hello there"


def test_say_of_64_kb_is_refused_clearly_and_the_executor_misses_no_tick(tmp_path):
    """Virtual clock: the refusal and a rule's 64 KB sentence (cut) leave the ticks alone."""
    cfg = write_config(tmp_path, clock="virtual")
    text = "word " * (64 * 1024 // 5)

    async def main():
        rt, task = await start_runtime(cfg)
        try:
            with pytest.raises(RequestError, match=f"over the {MAX_SENTENCE_CHARS}-character limit"):
                await rt.say(text)
            perf = await rt.performer.perform(Interaction([], text, Emotion.NORMAL), None)
            spoken = rt.speech.spoken[-1][2]
            return perf, spoken, rt.executor.status()
        finally:
            await stop_runtime(rt, task)

    perf, spoken, st = asyncio.run(main())
    assert not perf.errors and perf.speech_start_s is not None
    assert len(spoken) <= MAX_SENTENCE_CHARS
    assert st["missed"] == 0


@pytest.mark.realclock
def test_a_64_kb_sentence_on_the_real_clock_costs_no_missed_tick(tmp_path):
    """Real clock, in process: the kernel, the bound and the off-loop face together (on main
    this cost 27-55 missed ticks and 1.8 s of lateness)."""
    cfg = write_config(tmp_path, **{"executor.planner": "inline"})
    text = "word " * (64 * 1024 // 5)

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        await wait_ready(rt, task)
        await asyncio.sleep(0.3)
        m0 = rt.executor.status()["missed"]
        with pytest.raises(RequestError):
            await rt.say(text)
        await rt.performer.perform(Interaction([], text, Emotion.JOYFUL), None)
        await rt.say(text[:MAX_SENTENCE_CHARS])
        await asyncio.sleep(0.3)
        missed = rt.executor.status()["missed"] - m0
        rt.shutdown()
        assert await asyncio.wait_for(task, 60) == 0
        return missed

    assert asyncio.run(main()) <= 1     # a shared 2-core machine may lose one to another process
