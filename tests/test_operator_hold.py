"""An operator's stop sticks: on a real daemon, autonomous rules (idle, arrivals, utterances)
cannot move the robot out of it; only the operator resumes (`resume`, or a gesture)."""

import time

import pytest

pytestmark = pytest.mark.realclock


def test_an_operator_stop_holds_against_idle_rules_and_utterances_until_resumed(real_daemon):
    d = real_daemon(**{"rules.idle_s": 1.0})
    assert d.request("gesture", {"name": "SPREAD_BOTH"})["ok"]
    time.sleep(0.5)
    assert d.request("stop")["ok"]
    held = d.status()["executor"]
    reply = d.request("hear", {"sentence": "Where is the bathroom?"}, timeout_s=20)
    time.sleep(3.0)                                   # three idle periods: idle rules fire
    after = d.status()["executor"]
    assert held["holding"] and after["holding"] and after["hold_reason"] == "stop command"
    assert after["layers"] == {"gaze": None, "gesture": None, "face": None}
    assert reply["ok"] and any("refused until an operator resumes" in e for e in reply["result"]["errors"])
    assert d.request("resume")["result"] == {"resumed": True}
    time.sleep(0.5)
    assert not d.status()["executor"]["holding"]
    assert d.terminate() == 0


def test_rmdb_hear_while_held_says_the_gestures_were_not_played(real_daemon):
    """A lab saw `rmdb hear "Hello there"` after `rmdb stop` print "with GAZE, BYEBYE" as if
    played, and the record's errors named GAZE but not BYEBYE (never tried after GAZE)."""
    from conftest import rmdb

    d = real_daemon()
    assert d.request("stop")["ok"]
    record = d.request("hear", {"sentence": "Hello there"}, timeout_s=20)["result"]
    printed = rmdb("hear", "Hello there", "--socket", str(d.sock))
    assert d.terminate() == 0

    assert record["rule"] == "greetings.Hello", record
    assert [(g["name"], g["played"]) for g in record["gestures"]] == [("GAZE", False), ("BYEBYE", False)]
    assert all("refused until an operator resumes" in g["not_played"] for g in record["gestures"])
    assert {e.split(":")[0] for e in record["errors"]} >= {"GAZE", "BYEBYE"}, record["errors"]
    assert printed.returncode == 0, printed.stderr
    line = printed.stdout.strip()
    assert " with " not in line and "not played: GAZE" in line and "BYEBYE" in line, line
    assert "refused: holding (stop command)" in line, line
