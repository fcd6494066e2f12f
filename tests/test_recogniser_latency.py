"""`rmdb bench recogniser-latency`: the recording, the matching of utterances to clips, the
fit, and a short real measurement through pocketsphinx."""

import numpy as np
import pytest

from rmdb_runtime.bench.recogniser_latency import (cpu_latencies, espeak_clip, fit, make_model_recognizer,
                                                   match, recording)
from rmdb_runtime.errors import RmdbError
from rmdb_runtime.sensors.speech import SAMPLE_RATE_HZ, Utterance


def test_the_recording_places_each_clip_after_a_gap_and_says_where():
    x, spans = recording([np.ones(SAMPLE_RATE_HZ), np.ones(SAMPLE_RATE_HZ // 2)], gap_s=2.0)
    assert spans == [(2.0, 3.0), (5.0, 5.5)]
    assert len(x) == int(7.5 * SAMPLE_RATE_HZ)


def test_each_clip_takes_the_last_utterance_ending_in_it_or_its_gap():
    spans = [(2.0, 3.0), (5.0, 5.5)]
    u = [Utterance("a", (), 2.0, 2.4), Utterance("b", (), 2.5, 2.8), Utterance("c", (), 5.0, 5.3)]
    rows = match([(u[0], 0.1), (u[1], 0.4), (u[2], 0.5)], spans)
    assert [(r["heard"], r["pieces"], r["latency_s"]) for r in rows] == [("b", 2, 0.4), ("c", 1, 0.5)]
    assert rows[0]["from_voice_end_s"] == pytest.approx(0.4 + (2.8 - 3.0))
    assert match([], spans)[0]["heard"] is None


def test_the_fit_is_least_squares_base_plus_slope():
    rows = [{"speech_s": L, "latency_s": 0.3 + 0.2 * L, "heard": "x"} for L in (0.5, 1.0, 2.0, 4.0)]
    f = fit(rows)
    assert (f["base_s"], f["per_speech_s"]) == pytest.approx((0.3, 0.2))
    assert f["residual_sd_s"] == pytest.approx(0.0, abs=1e-9) and f["n"] == 4
    with pytest.raises(RmdbError, match="too few"):
        fit(rows[:2])


def test_pocketsphinx_decoding_whole_utterances_takes_longer_after_longer_ones():
    short = espeak_clip("hello", "en-us", 160)
    long = espeak_clip("could you tell me where the elevator is on this floor", "en-us", 160)
    x, spans = recording([short, long])
    pcm = np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes()
    rows = match(cpu_latencies(make_model_recognizer("pocketsphinx"), pcm), spans)
    assert all(r["heard"] for r in rows)
    assert rows[1]["speech_s"] > 2.5 * rows[0]["speech_s"]
    # both wait out the endpointer's silence window; the long one's decode costs more
    assert 0.1 < rows[0]["latency_s"] < rows[1]["latency_s"]
