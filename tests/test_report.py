"""`rmdb report`'s chapter-6 measures against logs computed by hand."""

import json

import pytest

from rmdb_runtime.experiments.report import after_heard_s, report, response_s, voice_response_s


def _utt(speaker, start, end, setpoint, voice, overlapped, interrupted=False, **extra):
    return {"event": "utterance", "speaker": speaker, "utterance": "x", "utterance_start_s": start,
            "utterance_end_s": end, "first_setpoint_s": setpoint, "speech_start_s": voice,
            "overlapped": overlapped, "interrupted": interrupted, "rule": "r", "answered": True, **extra}


# amy: arrives 1, speaks 2.0-3.0 (beta), 10.0-11.5 (alpha: the robot was still answering bob),
#      leaves 20.  bob: arrives 4, speaks 5.0-6.0 (beta), 9.0-10.0 (alpha, answered after he left
#      would be wrong: here he is still there), never leaves.  cy: arrives 7, never speaks.
#      The robot's voice starts before its gesture in every answer (the old min() would take it).
LOG = [
    {"event": "presence", "person": "amy", "action": "arrive", "t_s": 1.0},
    {"event": "arrival", "speaker": "amy", "interrupted": False, "overlapped": False, "gestures": []},
    _utt("amy", 2.0, 3.0, 3.5, 3.25, False),
    {"event": "presence", "person": "bob", "action": "arrive", "t_s": 4.0},
    # bob's greeting cut amy's answer short: an interruption that is not an utterance
    {"event": "arrival", "speaker": "bob", "interrupted": True, "overlapped": True, "gestures": []},
    _utt("bob", 5.0, 6.0, 6.25, 6.125, False),
    {"event": "presence", "person": "cy", "action": "arrive", "t_s": 7.0},
    _utt("bob", 9.0, 10.0, 10.75, 10.5, True, interrupted=True),
    _utt("amy", 10.0, 11.5, 12.5, 12.0, True, interrupted=True),
    {"event": "utterance", "speaker": "amy", "utterance": "late", "utterance_start_s": 18.0,
     "utterance_end_s": 19.0, "first_setpoint_s": None, "speech_start_s": None, "overlapped": True,
     "interrupted": False, "rule": None, "answered": False, "unanswered": "left"},
    {"event": "presence", "person": "amy", "action": "leave", "t_s": 20.0},
    _utt("bob", 23.0, 24.0, 24.5, 24.25, False),
]


@pytest.fixture
def log_path(tmp_path):
    path = tmp_path / "by_hand.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in LOG))
    return path


def test_response_is_end_of_speech_to_the_gestures_first_setpoint_and_voice_is_beside_it():
    r = _utt("amy", 2.0, 3.0, 3.5, 3.25, False, heard_s=3.125)
    assert response_s(r) == pytest.approx(0.5)          # not 0.25: the voice came first
    assert voice_response_s(r) == pytest.approx(0.25)
    assert after_heard_s(r) == pytest.approx(0.375)     # the recogniser took 0.125 s of it
    assert response_s({**r, "first_setpoint_s": None}) is None


def test_report_of_a_hand_computed_log(log_path):
    rep = report([str(log_path)])["systems"]["by_hand"]
    # beta: 3.5-3.0, 6.25-6.0, 24.5-24.0; alpha: 10.75-10.0, 12.5-11.5 (the unanswered one has none)
    assert rep["communications"] == {"alpha": 2, "beta": 3}
    assert rep["response_s"]["beta"]["mean"] == pytest.approx((0.5 + 0.25 + 0.5) / 3)
    assert rep["response_s"]["alpha"]["mean"] == pytest.approx((0.75 + 1.0) / 2)
    assert rep["voice_response_s"]["beta"]["mean"] == pytest.approx((0.25 + 0.125 + 0.25) / 3)
    assert rep["voice_response_s"]["alpha"]["mean"] == pytest.approx((0.5 + 0.5) / 2)
    assert rep["alpha_over_beta"] == pytest.approx(0.875 / (1.25 / 3))
    # residence from the start of the first utterance: amy 20 - 2; bob never left: the log's end
    # (24.0, his last utterance's end) - 5
    assert rep["residence_s"]["mean"] == pytest.approx(((20.0 - 2.0) + (24.0 - 5.0)) / 2)
    assert (rep["subjects"], rep["speakers"], rep["non_speakers"]) == (3, 2, 1)
    assert rep["speaker_ratio"] == pytest.approx(2 / 3)
    assert rep["interruptions"] == 3                      # bob's greeting and two utterances
    assert rep["unanswered"] == 1


def test_same_length_ratio_compares_alpha_and_beta_utterances_of_one_length(log_path):
    sl = report([str(log_path)])["systems"]["by_hand"]["alpha_over_beta_same_length"]
    # only 1.0 s has both: alpha bob 0.75; beta 0.5, 0.25, 0.5 (amy's 1.5 s alpha has no beta twin)
    assert sl["lengths_s"] == [1.0]
    assert (sl["alpha_matched"], sl["beta_matched"]) == (1, 3)
    assert sl["ratio"] == pytest.approx(0.75 / ((0.5 + 0.25 + 0.5) / 3))
