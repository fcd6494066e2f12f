"""The demo, its scenarios, the chapter-6 report and the four systems."""

import json

import pytest

from rmdb_runtime.experiments.demo import run_demo
from rmdb_runtime.experiments.report import read_log, report
from rmdb_runtime.experiments.scenario import ScenarioError, load_scenario

from conftest import REPO, rmdb


@pytest.mark.parametrize("name", ["reception", "crowd"])
def test_shipped_scenarios_load(name):
    s = load_scenario(REPO / "scenarios" / f"{name}.yaml")
    assert s.events and s.duration_s >= s.events[-1].t_s
    assert any(e.action == "say" for e in s.events)


@pytest.mark.parametrize("body, message", [
    ("events: []", "non-empty"),
    ("events:\n  - {t: 1.0, say: hi, by: amy}", "who has arrived"),
    ("events:\n  - {t: 1.0, arrive: amy, at: [0, 1]}", "x, y, z"),
    ("events:\n  - {t: 2.0, arrive: amy, at: [0, 1, 1]}\n  - {t: 1.0, leave: amy}", "before the previous"),
    ("events:\n  - {t: 1.0, arrive: amy, at: [0, 1, 1], say: hi}", "exactly one of"),
    ("events:\n  - {t: 1.0, jump: amy}", "exactly one of"),
    ("name: x\nevents: [\n", "not valid YAML"),
])
def test_bad_scenarios_are_rejected_with_file_and_line(tmp_path, body, message):
    path = tmp_path / "bad.yaml"
    path.write_text(body)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(path) in str(err.value) and message in str(err.value)
    if "event" in str(err.value) and "events:" in body and "[\n" not in body:
        assert f"{path}:" in str(err.value)


def test_demo_runs_the_reception_scenario_and_writes_its_report(tmp_path):
    lines = []
    summary = run_demo(REPO / "scenarios" / "reception.yaml", out_dir=tmp_path / "report",
                       echo=lines.append, gif=True)
    assert summary["utterances"] == 11 and summary["interruptions"] >= 2
    assert summary["fallbacks"] >= 1                                # the misheard question
    assert summary["colliding_frames"] == 0 and summary["missed_ticks"] == 0
    assert summary["clamped_ticks"] == 0
    for f in ("interactions.jsonl", "summary.json", "response_times.png", "hand_speed.png",
              "tick_timing.png", "robot.gif"):
        assert (tmp_path / "report" / f).stat().st_size > 0
    assert (tmp_path / "report" / "robot.gif").read_bytes()[:6] == b"GIF89a"
    text = "\n".join(lines)
    assert "amy: Where is the bathroom?" in text and "[interrupting]" in text
    records = read_log(tmp_path / "report" / "interactions.jsonl")
    assert {r["event"] for r in records} >= {"utterance", "arrival", "presence"}


def test_four_systems_interruptible_answers_interrupting_utterances_at_least_twice_as_fast(tmp_path):
    logs = []
    for system in ("UI+NP", "I+NP", "UI+P", "I+P"):
        out = tmp_path / system.replace("+", "_")
        run_demo(REPO / "scenarios" / "crowd.yaml", out_dir=out, system=system, echo=None, gif=False)
        logs.append(str(out / "interactions.jsonl"))
    rep = report(logs)
    systems = rep["systems"]
    assert list(systems) == ["UI+NP", "I+NP", "UI+P", "I+P"]
    for i, ui in (("I+NP", "UI+NP"), ("I+P", "UI+P")):
        a_i, a_ui = systems[i]["response_s"]["alpha"], systems[ui]["response_s"]["alpha"]
        assert a_i["n"] > 0 and a_ui["n"] > 0
        assert a_i["mean"] <= 0.5 * a_ui["mean"]
    assert all(s["subjects"] == 3 and s["speakers"] == 3 for s in systems.values())
    # non-parametric systems play gestures at their defaults
    np_recs = [r for r in read_log(logs[1]) if r["event"] == "utterance"]
    p_recs = [r for r in read_log(logs[3]) if r["event"] == "utterance"]
    def points(recs):
        return {json.dumps(g["params"], sort_keys=True) for r in recs for g in r["gestures"]
                if g["name"] == "POINT" and g["params"]}      # {}: cut before it was synthesised

    assert len(points(p_recs)) >= 2          # aimed at each place asked about
    assert len(points(np_recs)) == 1         # always the default direction


def test_report_rejects_a_corrupt_log_line_naming_it(tmp_path):
    log = tmp_path / "x.jsonl"
    log.write_text('{"event": "utterance"}\nnot json\n')
    r = rmdb("report", str(log))
    assert r.returncode == 1 and f"{log}:2" in r.stderr


def test_cli_demo_and_report(tmp_path):
    out = tmp_path / "demo"
    r = rmdb("demo", "--scenario", str(REPO / "scenarios" / "crowd.yaml"), "--out", str(out), "--no-gif",
             "--json", str(tmp_path / "s.json"), timeout=300)
    assert r.returncode == 0, r.stderr
    assert "robot:" in r.stdout and "response time p50" in r.stdout
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["scenario"] == "crowd"
    r = rmdb("report", str(out / "interactions.jsonl"), "--json", str(tmp_path / "r.json"), "--plots", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "response_by_system.png").exists()
