"""Speech recognition on the real clips (pocketsphinx), endpointing, keywords, the daemon's
speech coroutine fed from a file."""

import asyncio
import json
import wave

import numpy as np
import pytest

from rmdb_runtime.config import load_config
from rmdb_runtime.interaction.keywords import extract_keywords
from rmdb_runtime.daemon.app import Runtime
from rmdb_runtime.sensors.backends import make_recognizer
from rmdb_runtime.sensors.speech import SpeechError, VoskRecognizer, read_pcm, recognize_pcm, word_error_rate

from conftest import rmdb, write_config

pytest.importorskip("pocketsphinx")


def test_word_error_rate_counts_substitutions_insertions_and_deletions():
    assert word_error_rate("go forward ten meters", "go forward ten meters") == (0.0, 0, 4)
    assert word_error_rate("go forward ten meters", "go for ward ten") == (0.75, 3, 4)
    assert word_error_rate("a b", "") == (1.0, 2, 2)


@pytest.mark.data
def test_pocketsphinx_recognises_the_shared_clips_with_word_confidences(shared_data):
    rec = make_recognizer("pocketsphinx", streaming=False)   # whole utterances: the file tools' path
    utts = recognize_pcm(rec, read_pcm(shared_data / "speech" / "goforward.raw"))
    assert [u.text for u in utts] == ["go forward ten meters"]
    u = utts[0]
    assert all(0.0 <= w.confidence <= 1.0 for w in u.words)
    assert u.start_s < u.words[0].start_s < u.words[-1].end_s <= u.end_s + 0.5
    # the end-of-utterance mark is near the end of the audio's speech, not the file's end
    audio_s = len(read_pcm(shared_data / "speech" / "goforward.raw")) / 32000
    assert 1.0 < u.end_s <= audio_s + 0.01
    cards = recognize_pcm(rec, read_pcm(shared_data / "speech" / "cards" / "005.wav"))
    hyp = " ".join(c.text for c in cards)
    assert word_error_rate("eight of spades four of clubs seven of hearts", hyp)[0] <= 0.25


@pytest.mark.data
def test_a_file_with_two_utterances_is_split_at_the_pause(shared_data, tmp_path):
    a = read_pcm(shared_data / "speech" / "cards" / "001.wav")
    b = read_pcm(shared_data / "speech" / "cards" / "003.wav")
    pcm = a + b"\0" * 32000 + b        # one second of silence between them
    utts = recognize_pcm(make_recognizer("pocketsphinx", streaming=False), pcm)
    assert [u.text for u in utts] == ["ten of clubs", "seven of clubs"]
    assert utts[0].end_s < utts[1].start_s


def test_stereo_44k_wav_is_converted_to_16k_mono(tmp_path):
    t = np.arange(44100) / 44100
    x = (3000 * np.sin(2 * np.pi * 440 * t)).astype("<i2")
    path = tmp_path / "tone.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(44100)
        w.writeframes(np.stack([x, x], 1).tobytes())
    pcm = read_pcm(path)
    assert len(pcm) == 2 * 16000
    with pytest.raises(SpeechError, match="not a readable WAV"):
        bad = tmp_path / "bad.wav"
        bad.write_bytes(b"RIFF0000WAVEjunk")
        read_pcm(bad)


def test_a_missing_vosk_model_names_the_path_and_where_to_get_one(tmp_path):
    with pytest.raises(SpeechError) as err:
        VoskRecognizer(tmp_path / "no-model")
    msg = str(err.value)
    assert "no-model" in msg and "alphacephei.com/vosk/models" in msg and "speech.vosk_model" in msg


def test_keywords_score_names_highest_and_fold_in_confidence():
    kw = extract_keywords("my name is kondo", confidences={"kondo": 0.9, "name": 0.5}, names={"Kondo"})
    assert kw["kondo"] == pytest.approx(90.0)
    plain = extract_keywords("my name is kondo")
    assert kw["name"] == pytest.approx(0.5 * plain["name"]) and plain["my"] < plain["name"] < plain["kondo"]
    assert kw["my name is kondo"] == min(kw.values())


@pytest.mark.data
def test_cli_sense_speech_prints_words_keywords_and_the_utterance_end(shared_data, tmp_path):
    out = tmp_path / "s.json"
    r = rmdb("sense", "speech", str(shared_data / "speech" / "goforward.raw"), "--backend", "pocketsphinx",
             "--general", "--json", str(out), timeout=120)
    assert r.returncode == 0, r.stderr
    result = json.loads(out.read_text())
    u = result["utterances"][0]
    assert u["text"] == "go forward ten meters" and u["end_s"] > 1.0
    assert u["keywords"]["meters"] > u["keywords"]["go forward ten meters"]
    r = rmdb("sense", "speech", str(tmp_path / "missing.wav"), "--backend", "pocketsphinx")
    assert r.returncode == 1 and "missing.wav" in r.stderr


@pytest.mark.data
def test_daemon_hears_an_utterance_from_its_audio_source_and_answers(shared_data, tmp_path):
    clip = shared_data / "speech" / "goforward.raw"
    # the general model, decoding whole utterances (test_speech_vocabulary feeds a file
    # through the rules' vocabulary and the streaming decoder)
    cfg = write_config(tmp_path, **{"speech.backend": "pocketsphinx", "speech.device": f"file:{clip}",
                                    "executor.planner": "inline", "speech.rules_vocabulary": False,
                                    "speech.streaming": False, "rules.idle_s": 1000.0})

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        log = tmp_path / "interactions.jsonl"
        for _ in range(1800):   # the recogniser starts in a process of its own
            await asyncio.sleep(0.05)
            if log.exists() and log.read_text().strip():
                break
        rt.shutdown()
        assert await asyncio.wait_for(task, 60) == 0
        return [json.loads(line) for line in log.read_text().splitlines()]

    records = asyncio.run(main())
    assert records and records[0]["utterance"] == "go forward ten meters"
    r = records[0]
    # the event is dated at the end-of-utterance mark, before the rule was selected
    assert r["utterance_end_s"] <= r["selected_s"]


def test_stop_words_come_from_a_per_language_file_and_a_missing_one_is_a_config_error(tmp_path):
    from rmdb_runtime.errors import ConfigError

    words = tmp_path / "xx.txt"
    words.write_text("# a made-up language\nbla\nblu\n")
    kw = extract_keywords("bla kondo blu", "xx", stopwords_file=str(words))
    assert kw["kondo"] > kw["bla"] == kw["blu"]
    cfg = write_config(tmp_path, **{"rules.language": "tlh"})
    with pytest.raises(ConfigError, match=r"config.yaml:\d+: key 'rules.language'.*tlh.*stopwords"):
        load_config(cfg)
