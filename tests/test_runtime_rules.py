"""Sensors -> selector -> performer -> executor, in a running runtime."""

import asyncio
import json
import shutil
import signal
import subprocess
import sys
import time

import pytest

from rmdb_runtime.config import load_config
from rmdb_runtime.client import request
from rmdb_runtime.daemon.app import Runtime

from conftest import REPO, rmdb, start_runtime as _start, stop_runtime as _stop, write_config


def test_editing_a_rule_file_takes_effect_within_a_second_of_runtime(tmp_path):
    rules = tmp_path / "rules"
    shutil.copytree(REPO / "rules", rules)
    cfg = write_config(tmp_path, clock="virtual", **{"rules.directory": str(rules)})

    async def main():
        rt, task = await _start(cfg)
        rec = await rt.hear("do you like sports", at=[0.4, 1.2, 1.5])
        assert rec["rule"] == "smalltalk.Sports" and "tennis" in rec["sentence"]
        src = (rules / "smalltalk.py").read_text()
        (rules / "smalltalk.py").write_text(src.replace("I love tennis.", "I love golf now."))
        t_edit = rt.clock.now()
        while True:
            rec = await rt.hear("do you like sports")
            if "golf" in rec["sentence"]:
                break
            assert rt.clock.now() - t_edit < 1.0, "edit not live after 1 s of runtime"
            await rt.clock.sleep(0.05)
        reload_s = rt.clock.now() - t_edit
        # a broken edit: reported with file and line, the previous version keeps answering
        (rules / "smalltalk.py").write_text(src.replace("class Sports(Rule):", "class Sports(Rule)"))
        await rt.clock.sleep(0.6)
        status = rt.rules_status()
        err = status["errors"][str(rules / "smalltalk.py")]
        assert "smalltalk.py:" in err and "SyntaxError" in err
        assert "golf" in (await rt.hear("do you like sports"))["sentence"]
        # a new file joins, a deleted one leaves
        (rules / "extra.py").write_text(
            "from rmdb_runtime.rules import Interaction, Rule, gesture\n"
            "class Pineapple(Rule):\n"
            "    def precondition(self, ctx):\n"
            "        return ctx.score_any(['pineapple']) * 10\n"
            "    def interaction(self, ctx):\n"
            "        return Interaction([gesture('YES')], 'I like pineapple.')\n")
        await rt.clock.sleep(0.6)
        assert (await rt.hear("pineapple"))["rule"] == "extra.Pineapple"
        (rules / "extra.py").unlink()
        await rt.clock.sleep(0.6)
        assert (await rt.hear("pineapple"))["rule"] == "fallback"
        await _stop(rt, task)
        return reload_s

    # simulated seconds from the edit until the new text answered; includes gesture synthesis
    # time in worker threads, during which the free-running virtual clock keeps going
    assert asyncio.run(main()) < 1.0


def test_interactions_are_logged_with_their_timings_and_interruptions(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await _start(cfg)
        await rt.person_at("speaker", [0.4, 1.2, 1.5])
        await rt.clock.sleep(16.0)  # greeted; the greeting (GAZE and a captured wave, ~12.5 s) has ended
        first = await rt.hear("can we dance", at=[0.5, 1.2, 1.5])   # she stepped closer
        await rt.clock.sleep(0.5)  # mid-gesture and mid-sentence
        second = await rt.hear("where is the bathroom")
        await rt.clock.sleep(0.2)
        await _stop(rt, task)
        return first, second

    first, second = asyncio.run(main())
    logged = [json.loads(l) for l in (tmp_path / "interactions.jsonl").read_text().splitlines()]
    assert [(l["event"], l.get("rule")) for l in logged[:2]] == [("presence", None),
                                                                 ("arrival", "greetings.GreetNewcomer")]
    lines = [l for l in logged if l["event"] == "utterance"]
    assert [l["rule"] for l in lines] == ["smalltalk.Dance", "directions.WhereBathroom"]
    assert lines[0]["interrupted"] is False and lines[1]["interrupted"] is True
    for rec in lines:
        assert rec["utterance_end_s"] <= rec["selected_s"] <= rec["first_setpoint_s"]
        assert rec["speech_start_s"] is not None and rec["score"] > 0
    assert lines[1]["gestures"][0]["name"] == "POINT"
    assert lines[1]["gestures"][0]["params"]["x"] == pytest.approx(1.6)  # config location
    assert lines[0]["speaker_position_m"] == [0.5, 1.2, 1.5]


def test_parametric_off_plays_gestures_at_their_defaults(tmp_path):
    cfg = write_config(tmp_path, clock="virtual", **{"rules.parametric": False})

    async def main():
        rt, task = await _start(cfg)
        rec = await rt.hear("where is the bathroom", at=[0.5, 1.2, 1.5])
        await _stop(rt, task)
        return rec

    rec = asyncio.run(main())
    defaults = {"x": 0.5, "y": 0.8, "z": 1.5}
    assert {k: rec["gestures"][0]["params"][k] for k in "xyz"} == defaults


def test_idle_and_arrival_events_drive_action_rules(tmp_path):
    cfg = write_config(tmp_path, clock="virtual", **{"rules.idle_s": 2.0})

    async def main():
        rt, task = await _start(cfg)
        await rt.person_at("amy", [-0.6, 1.1, 1.4])
        await rt.clock.sleep(0.5)
        await rt.clock.sleep(18.0)   # the greeting (GAZE and a captured wave, ~12.5 s), then idle time
        await _stop(rt, task)
        return [r for r in rt.interaction_log.records if r["event"] != "presence"]

    recs = asyncio.run(main())
    rules = [r["rule"] for r in recs]
    # before amy arrives the robot may idle alone; her arrival is greeted, then idle gaze
    arrival = rules.index("greetings.GreetNewcomer")
    assert set(rules[:arrival]) <= {"idle.IdleAlone"}
    assert "idle.IdleGaze" in rules[arrival + 1:]
    assert recs[arrival]["speaker"] == "amy"


def test_hear_through_the_cli_on_a_running_daemon(daemon):
    cfg, proc, tmp = daemon
    c = ["--config", str(cfg)]
    r = rmdb(*c, "hear", "What is your name?", "--speaker-at", "0.3,1.2,1.5")
    assert r.returncode == 0, r.stderr
    assert "rule name.WhatYourName" in r.stdout and "POINT_AT_MYSELF" in r.stdout
    r = rmdb(*c, "hear", "My name is Ken", "--json")
    rec = json.loads(r.stdout)
    assert rec["rule"] == "name.MyNameIs" and "Ken" in rec["sentence"]
    r = rmdb(*c, "hear", "--speaker-at", "1,2", "hello")
    assert r.returncode == 1 and "expected x,y,z" in r.stderr
    st = json.loads(rmdb(*c, "status", "--json").stdout)
    # the speaker at --speaker-at arrived: greeted (an interaction) before the two answers
    assert st["rules"]["loaded"] >= 30 and st["rules"]["interactions"] == 3
    log = [json.loads(line) for line in (tmp / "interactions.jsonl").read_text().splitlines()]
    assert [r["event"] for r in log] == ["presence", "arrival", "utterance", "utterance"]


def test_rules_check_reports_broken_files_by_line(tmp_path):
    (tmp_path / "ok.py").write_text((REPO / "rules" / "goodbye.py").read_text())
    (tmp_path / "bad.py").write_text("from rmdb_runtime.rules import Rule\nclass X(Rule):\n    def f(:\n")
    r = rmdb("rules", "check", str(tmp_path))
    assert r.returncode == 1
    assert "ok    ok.py:Goodbye" in r.stdout and "bad.py:3: SyntaxError" in r.stdout
    assert rmdb("rules", "check").returncode == 0


def test_daemon_on_redis_survives_redis_restarting(tmp_path, redis_server):
    cfg = write_config(tmp_path, **{"kv.backend": "redis", "kv.url": redis_server.url,
                                    "kv.namespace": "robotA"})
    proc = subprocess.Popen([sys.executable, "-m", "rmdb_runtime.cli", "--config", str(cfg), "run"],
                            cwd=REPO, stderr=subprocess.PIPE, text=True)
    sock = tmp_path / "control.sock"
    try:
        for _ in range(1200):
            if sock.exists():
                try:
                    request(sock, "ping", timeout_s=1)
                    break
                except Exception:  # noqa: BLE001
                    pass
            time.sleep(0.05)
        rec = request(sock, "hear", {"sentence": "what is your name"})["result"]
        assert rec["posteffect"] == "committed"
        import redis

        r = redis.Redis.from_url(redis_server.url, decode_responses=True)
        assert r.get("robotA:hri.alreadyAskedName") == "true"
        assert r.get("robotA:robot.name") == "Actroid"
        redis_server.stop()
        rec = request(sock, "hear", {"sentence": "how old are you"})["result"]
        assert rec["rule"] == "identity.HowOldAreYou"  # still answers, on an empty snapshot
        assert rec["posteffect"] == "kv_error"
        assert proc.poll() is None
        redis_server.start()
        for _ in range(50):
            rec = request(sock, "hear", {"sentence": "how old are you"})["result"]
            if rec["posteffect"] == "committed":
                break
            time.sleep(0.1)
        assert rec["posteffect"] == "committed"
        assert r.get("robotA:hri.alreadyAskedAge") == "true"
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    err = proc.stderr.read()
    assert "unreachable" in err


def test_uninterruptible_systems_wait_for_the_current_interaction(tmp_path):
    cfg = write_config(tmp_path, clock="virtual", **{"executor.interruptible": False})

    async def main():
        rt, task = await _start(cfg)
        first = await rt.hear("can we dance", at=[0.5, 1.2, 1.5])
        await rt.clock.sleep(0.5)
        t_said = rt.clock.now()
        second = await rt.hear("where is the bathroom")
        await _stop(rt, task)
        return first, second, t_said

    first, second, t_said = asyncio.run(main())
    assert second["interrupted"] is False
    # the dance (3 swings, ~4 s) and its sentence ran to the end before the answer started
    assert second["first_setpoint_s"] - t_said > 2.0


def test_a_crashing_component_is_restarted_with_backoff(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt = Runtime(load_config(cfg))
        calls = []

        async def flaky():
            calls.append(1)
            if len(calls) < 3:
                raise RuntimeError("sensor thread died")

        await rt.supervise("flaky", flaky)
        return calls, rt.restarts

    calls, restarts = asyncio.run(main())
    assert len(calls) == 3 and restarts == {"flaky": 2}


def test_memory_kv_snapshot_survives_a_daemon_restart(tmp_path):
    snap = tmp_path / "kv.json"
    cfg = write_config(tmp_path, clock="virtual", **{"kv.snapshot_path": str(snap)})

    async def session(sentence):
        rt, task = await _start(cfg)
        rec = await rt.hear(sentence)
        await _stop(rt, task)
        return rec

    assert asyncio.run(session("what is your name"))["rule"] == "name.WhatYourName"
    assert json.loads(snap.read_text())["actroid1:hri.alreadyAskedName"] == "true"
    # the flag persisted: the second daemon does not ask again
    assert asyncio.run(session("what is your name"))["rule"] != "name.WhatYourName"
