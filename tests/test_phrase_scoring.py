"""Which rule phrases forced scoring considers (sound distance against the whole free
reading), and the speech bench's tuning objective that chooses its thresholds."""

import pytest

pytest.importorskip("pocketsphinx")    # the CMU dictionary the phones come from

from rmdb_runtime.bench.speech_bench import objective  # noqa: E402
from rmdb_runtime.sensors.phrase_scoring import nearest_phrases, sound_distance  # noqa: E402


def test_a_short_phrase_matching_only_part_of_the_reading_is_far():
    # tester's report item 4: "hello" was forced onto "How old are you?" read "hello do not you"
    assert sound_distance(("hello",), "hello do not you".split()) == 1.0
    assert sound_distance(("bathroom",), "welcome to the room".split()) == 1.0


def test_a_misheard_reading_of_the_whole_phrase_stays_near():
    assert sound_distance("what is your name".split(), "what did your name".split()) < 0.4
    assert sound_distance("how old are you".split(), "hello not you".split()) <= 0.6


def test_the_phrase_that_explains_the_whole_reading_ranks_first():
    near = nearest_phrases("hello not you".split(), [("hello",), tuple("how old are you".split())], 2)
    assert near[0][1] == tuple("how old are you".split())


def test_a_question_heard_with_a_word_it_did_not_say_lowers_the_tuning_objective():
    base = {"keyword_recall": 0.8, "false_rule_rate": 0.0, "wrong_keyword_rate": 0.0}
    assert objective(dict(base, wrong_keyword_rate=0.1)) < objective(base)
