"""Speech that listens for what the rules listen for: Table 5.1 scoring, normalisation, the
rules' vocabulary (and its reload), names' pronunciations, the file microphone with the TTS
gate, and the five emotions' voices."""

import asyncio
import json
import shutil
import subprocess
import textwrap

import pytest

from rmdb_runtime.daemon.dialogue import FACE_OFFSETS, VOICES
from rmdb_runtime.interaction.keywords import NAME_SCORE, extract_keywords, normalize
from rmdb_runtime.interaction.rules import Context, Emotion, RuleSet, Snapshot, contains_any, select
from rmdb_runtime.interaction.vocabulary import NAME_SLOT, build_vocabulary, names_from_kv
from rmdb_runtime.sensors.language_model import build_arpa

from conftest import REPO, hear_through_file_microphone, write_config

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng not installed")
TABLE_5_1 = ["My name is Kondo.", "Please call me Kondo.", "I am Kondo.", "This is Kondo.", "Kondo."]


@pytest.fixture(scope="module")
def shipped():
    rs = RuleSet(REPO / "rules")
    assert rs.errors == {}
    return rs.rules()


def context(sentence, kv, rules):
    vocab = build_vocabulary(rules)
    kw = extract_keywords(sentence, known=vocab.words)
    return Context("utterance", kw, sentence, None, (), 0.0, Snapshot(kv))


@pytest.mark.parametrize("sentence", TABLE_5_1)
def test_table_5_1_gives_the_name_the_top_score_and_the_name_reply_after_what_is_your_name(shipped, sentence):
    kv = {}
    asked = select(shipped, context("What is your name?", kv, shipped))
    assert type(asked.rule).__name__ == "WhatYourName"
    ctx = context("What is your name?", kv, shipped)
    asked.rule.posteffect(ctx)
    kv.update(ctx.writes)
    answer = context(sentence, kv, shipped)
    singles = {k: v for k, v in answer.keywords.items() if " " not in k}
    assert max(singles, key=singles.get) == "kondo" and singles["kondo"] == NAME_SCORE
    assert all(v < NAME_SCORE for k, v in singles.items() if k != "kondo")
    choice = select(shipped, answer)
    assert type(choice.rule).__name__ == "MyNameIs"
    assert choice.interaction.sentence.startswith("Your name is Kondo, isn't it?")
    choice.rule.posteffect(answer)
    assert answer.writes["names.kondo"] == "Kondo"      # heard names are kept for the recogniser


def test_keyword_scores_follow_table_5_1_rarity_order():
    kw = extract_keywords("My name is Kondo.")
    assert kw["kondo"] == 100 > kw["name"] > kw["my"]
    call = extract_keywords("Please call me Kondo.")
    assert call["call"] > call["me"]
    # Table 5.1's scores within 10 points
    assert kw["name"] == pytest.approx(46, abs=10) and call["call"] == pytest.approx(39, abs=10)
    assert extract_keywords("this is kondo")["this"] == pytest.approx(18, abs=10)


def test_normalisation_joins_compounds_spells_out_contractions_and_numbers():
    assert normalize("Good bye!") == "goodbye"
    assert normalize("OK, thanks") == normalize("okay thanks") == "okay thanks"
    assert normalize("I'm Kondo") == "i am kondo"
    assert normalize("What's the time? It's 3") == "what is the time it is three"
    assert normalize("room 42") == "room forty two"
    assert "goodbye" in extract_keywords("good bye")


def test_contains_any_and_heard_match_phrases_on_whole_words(shipped):
    assert contains_any("who are you", ["you"])                 # the whole-sentence keyword
    assert not contains_any("young", ["you"]) and not contains_any("this", ["I"])
    ctx = context("Good bye, I'm off", {}, shipped)
    assert ctx.heard("goodbye") and ctx.heard("i am") and ctx.heard("I'm") and not ctx.heard("off to")
    assert type(select(shipped, context("good bye", {}, shipped)).rule).__name__ == "Goodbye"


def test_vocabulary_comes_from_declarations_code_locations_and_names(shipped):
    vocab = build_vocabulary(shipped, ["bathroom", "cafeteria"], ["Kondo"])
    for w in ("bathroom", "toilet", "elevator", "old", "name", "goodbye", "cafeteria", "robot"):
        assert w in vocab.words, w
    assert ("my", "name", "is", NAME_SLOT) in vocab.phrases       # MyNameIs.listens_for
    assert ("my", "name", "is", "kondo") in vocab.sentences()
    assert names_from_kv({"names.kondo": "Kondo", "robot.name": "Actroid"}) == {"Kondo"}


def test_vocabulary_follows_a_rule_reload(tmp_path):
    f = tmp_path / "museum.py"
    f.write_text(textwrap.dedent('''
        from rmdb_runtime.rules import Interaction, Rule

        class Dinosaur(Rule):
            def precondition(self, ctx):
                return ctx.score_any(["dinosaur", "fossil"])

            def interaction(self, ctx):
                return Interaction([], "Room three.")
    '''))
    rs = RuleSet(tmp_path)
    assert {"dinosaur", "fossil"} <= build_vocabulary(rs.rules()).words
    f.write_text(f.read_text().replace('"fossil"', '"skeleton"') + textwrap.dedent('''
        class Planets(Rule):
            listens_for = ("show me the planets",)

            def interaction(self, ctx):
                return Interaction([], "Upstairs.")
    '''))
    assert rs.poll()
    words = build_vocabulary(rs.rules()).words
    assert {"dinosaur", "skeleton", "planets"} <= words and "fossil" not in words


def test_the_biased_language_model_is_a_distribution_that_keeps_general_words():
    text = build_arpa([("where", "is", "the", "bathroom"), ("hello",)], {"the": 5.0, "cat": 1.0, "is": 3.0})
    uni = {}
    for line in text.split("\\1-grams:")[1].split("\\2-grams:")[0].strip().splitlines():
        parts = line.split()
        if parts[1] != "<s>":
            uni[parts[1]] = 10 ** float(parts[0])
    assert sum(uni.values()) == pytest.approx(1.0, abs=1e-3)
    assert uni["cat"] > 0 and uni["bathroom"] > 0


@needs_espeak
def test_a_name_missing_from_the_dictionary_gets_an_espeak_pronunciation():
    ps = pytest.importorskip("pocketsphinx")
    from rmdb_runtime.sensors.pronounce import espeak_to_arpabet, g2p

    assert espeak_to_arpabet("k_'0_n_d_oU") == "K AA N D OW"
    phones = g2p("zorvathian")
    assert phones and all(p.isalpha() and p.isupper() for p in phones.split())
    d = ps.Decoder(loglevel="ERROR")
    assert d.lookup_word("zorvathian") is None
    d.add_word("zorvathian", phones, True)                      # the decoder accepts the phones
    assert d.lookup_word("zorvathian") == phones


def test_five_emotions_have_three_faces_and_five_distinct_voices():
    assert [e.value for e in Emotion] == ["NORMAL", "SAD", "ANGRY", "JOYFUL", "HAPPY"]
    assert len({tuple(sorted(FACE_OFFSETS[e].items())) for e in Emotion}) == 3
    assert FACE_OFFSETS[Emotion.SAD] == FACE_OFFSETS[Emotion.ANGRY]
    assert FACE_OFFSETS[Emotion.JOYFUL] == FACE_OFFSETS[Emotion.HAPPY]
    assert len({VOICES[e] for e in Emotion}) == 5


def _espeak_wav(path, text, voice="en-us"):
    subprocess.run(["espeak-ng", "-w", str(path), "-v", voice, "-s", "160", "--", text], check=True)


@needs_espeak
@pytest.mark.services
@pytest.mark.parametrize("backend", ["pocketsphinx", "whisper"])
def test_the_tts_gate_keeps_the_robots_own_voice_out_of_the_recogniser(tmp_path, backend):
    pytest.importorskip("pocketsphinx")
    if backend == "whisper":
        pytest.importorskip("faster_whisper")
    from rmdb_runtime.sensors.backends import make_recognizer
    from rmdb_runtime.sensors.listener import SpeechListener

    wav = tmp_path / "own.wav"
    _espeak_wav(wav, "What is your name?")
    rec = make_recognizer(backend)   # one decoder for both runs: each run resets its stream

    def listen(gate):
        heard = []

        async def main():
            ls = SpeechListener(rec, lambda u, t0: heard.append(u.text), f"file:{wav}",
                                realtime_files=False, gate=gate)
            await ls.run()
            return ls

        return asyncio.run(main()), heard

    open_mic, heard = listen(lambda: False)
    assert heard and open_mic.gated_blocks == 0
    if backend == "whisper":     # it hears espeak-ng's question right, even without the rules' prompt
        assert heard == ["what is your name"]
    gated, heard = listen(lambda: True)                        # the robot is speaking throughout
    assert heard == [] and gated.gated_blocks > 0


@needs_espeak
@pytest.mark.services
def test_a_wav_through_the_file_microphone_reaches_a_rule(tmp_path):
    pytest.importorskip("pocketsphinx")
    wav = tmp_path / "visitor.wav"
    _espeak_wav(wav, "What is your name?")
    cfg = write_config(tmp_path, **{"speech.backend": "pocketsphinx", "speech.device": f"file:{wav}",
                                    "executor.planner": "inline"})

    records, status = hear_through_file_microphone(cfg, tmp_path / "interactions.jsonl")
    heard = [r for r in records if r.get("event") == "utterance"]
    assert heard, records
    assert heard[0]["rule"] == "name.WhatYourName", {k: heard[0].get(k) for k in ("utterance", "keywords", "rule")}
    speech = status["sensors"]["speech"]
    assert speech["vocabulary"]["words"] > 50 and speech["keyword_latency_p95_s"] is not None


def test_the_vosk_grammar_lists_phrases_with_names_words_and_unknown(shipped):
    from rmdb_runtime.sensors.speech import UNKNOWN_WORD, vosk_grammar

    grammar = json.loads(vosk_grammar(build_vocabulary(shipped, ["bathroom"], ["Kondo"])))
    assert grammar[-1] == UNKNOWN_WORD                     # speech outside the rules stays unknown
    assert "my name is kondo" in grammar and "where is the bathroom" in grammar and "kondo" in grammar
    assert not any("{name}" in g for g in grammar)


def test_the_phrase_grammar_lists_declared_phrases_with_names_and_agreement_counts_content_words(shipped):
    from rmdb_runtime.sensors.phrase_grammar import agreement, jsgf

    voc = build_vocabulary(shipped, ("bathroom",), ("Kondo",))
    declared = {" ".join(p) for p in voc.declared_sentences()}
    assert {"my name is kondo", "what is your name", "bathroom"} <= declared
    assert "appreciate" not in declared            # a scoring literal, not a declared phrase
    text = jsgf(voc.declared_sentences(), lambda w: w != "kondo")
    assert text.startswith("#JSGF V1.0;") and "what is your name" in text and "kondo" not in text
    assert jsgf([("kondo",)], lambda w: False) is None
    assert agreement(["please", "where", "is", "the", "bathroom"], "so where is a bath room".split()) == 0.5
    assert agreement(["please"], ["please"]) == 0.0


@needs_espeak
def test_the_phrase_reading_is_kept_only_when_the_language_model_agrees(shipped, tmp_path):
    from rmdb_runtime.sensors.language_model import BiasSettings
    from rmdb_runtime.sensors.speech import PocketsphinxRecognizer, read_pcm

    voc = build_vocabulary(shipped, ("bathroom",), ("Kondo",))
    declared = {" ".join(p) for p in voc.declared_sentences()}
    wav = tmp_path / "q.wav"
    _espeak_wav(wav, "Where is the bathroom?")
    pcm = read_pcm(wav)
    loose = PocketsphinxRecognizer(bias=BiasSettings(phrase_grammar=True, min_agreement=0.0))
    loose.set_vocabulary(voc)
    u = loose.decode(0.0, 1.0, pcm)
    assert u.phrase_text and u.phrase_agreement is not None
    kept = u.text.split()
    assert " ".join(w for w in kept if w not in ("please", "so", "well", "oh", "and", "excuse", "me", "thanks")) in declared
    strict = PocketsphinxRecognizer(bias=BiasSettings(phrase_grammar=True, min_agreement=1.01))
    strict.set_vocabulary(voc)
    v = strict.decode(0.0, 1.0, pcm)
    assert v.phrase_text == u.phrase_text and v.lm_text == ""      # never kept: the model's own reading
    assert v.text != u.phrase_text or u.phrase_agreement == 1.0
