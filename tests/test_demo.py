"""The demo, its scenarios, the chapter-6 report and the four systems."""

import json
import re

import numpy as np
import pytest
import yaml

from rmdb_runtime.experiments.demo import SYSTEMS, run_demo
from rmdb_runtime.experiments.harness import config_copy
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
    ("events:\n  - {t: 1.0, arrive: amy, at: [0, 1, 1]}\n  - {t: 2.0, say: hi, by: amy, lasts: -1}",
     "'lasts' must be a positive"),
    ("events:\n  - {t: 1.0, arrive: amy, at: [0, 1, 1], lasts: 2}", "belongs to a 'say'"),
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
                       echo=lines.append, gif=True, charge=False)
    assert summary["utterances"] == 11 and summary["interruptions"] >= 2
    assert summary["fallbacks"] >= 1                                # the misheard question
    assert summary["colliding_frames"] == 0 and summary["missed_ticks"] == 0
    assert summary["clamped_ticks"] == 0 and summary["warm_up_s"] > 0
    for f in ("interactions.jsonl", "summary.json", "response_times.png", "hand_speed.png",
              "tick_timing.png", "robot.gif"):
        assert (tmp_path / "report" / f).stat().st_size > 0
    assert (tmp_path / "report" / "robot.gif").read_bytes()[:6] == b"GIF89a"
    text = "\n".join(lines)
    assert "amy: Where is the bathroom?" in text and "[interrupting]" in text
    records = read_log(tmp_path / "report" / "interactions.jsonl")
    assert {r["event"] for r in records} >= {"utterance", "arrival", "presence"}


LATENCY_S = 0.3    # a configured recogniser latency: every utterance pays the same
TICK_S = 1 / 30.0  # the executor's period (config.yaml executor.rate_hz)


@pytest.fixture(scope="module")
def four_systems(tmp_path_factory):
    """scenarios/crowd.yaml under the four systems, computation outside simulated time
    (deterministic): {system: (report folder, console lines, summary)}."""
    root = tmp_path_factory.mktemp("four")
    cfg = config_copy(root, {"speech.virtual_latency_s": LATENCY_S})
    out = {}
    for system in SYSTEMS:
        lines: list[str] = []
        folder = root / system.replace("+", "_")
        summary = run_demo(REPO / "scenarios" / "crowd.yaml", cfg, out_dir=folder, system=system,
                           echo=lines.append, gif=False, charge=False)
        out[system] = (folder, lines, summary)
    return out


def _records(folder):
    return [r for r in read_log(folder / "interactions.jsonl") if r["event"] != "presence"]


def _defaults(name):
    doc = yaml.safe_load((REPO / "database" / "gestures" / f"{name}.yaml").read_text())
    return {k: v["default"] for k, v in (doc.get("parameters") or {}).items()}


def test_np_systems_look_ahead_and_play_defaults_while_p_systems_track_and_parameterise(four_systems):
    for system, (folder, _, _) in four_systems.items():
        rec = np.load(folder / "recording.npz")
        ch = list(rec["channels"])
        q = rec["commanded"]
        # where the eyes look (their mean yaw: vergence aside) over the whole run
        version = 0.5 * (q[:, ch.index("eye_yaw_l")] + q[:, ch.index("eye_yaw_r")])
        gestures = [g for r in _records(folder) for g in r["gestures"] if g["params"]]
        if system.endswith("NP"):   # thesis 6.2.2: people assumed in front, no parameter anywhere
            assert np.abs(version).max() < 1e-9, system
            # (derived values the synthesis adds, such as POINT's side, are not parameters)
            assert all({k: g["params"][k] for k in _defaults(g["name"])} == _defaults(g["name"])
                       for g in gestures), system
        else:                       # the gaze follows speakers on both sides; POINT aims
            assert version.min() < -0.02 and version.max() > 0.02, system
            gaze_phi = {round(g["params"]["phi"], 2) for g in gestures if g["name"] == "GAZE"}
            assert max(abs(phi) for phi in gaze_phi) > 0.1, system     # GAZE aimed at someone
            if system.startswith("I+"):   # answering everyone, it aims GAZE to both sides (an
                assert min(gaze_phi) < -0.1 and max(gaze_phi) > 0.1, system   # UI system answers fewer)
            points = {json.dumps(g["params"], sort_keys=True) for g in gestures if g["name"] == "POINT"}
            assert len(points) >= 2 or system.startswith("UI"), system
            assert any(g["params"] != _defaults(g["name"]) for g in gestures), system


def test_interruptible_answers_interrupting_utterances_as_fast_as_others_uninterruptible_twice_slower(
        four_systems):
    """Thesis 6.1.2: interruptible alpha within 1.2x of its beta; uninterruptible alpha >= 2x."""
    rep = report([str(folder / "interactions.jsonl") for folder, _, _ in four_systems.values()])
    systems = rep["systems"]
    assert list(systems) == ["UI+NP", "I+NP", "UI+P", "I+P"]
    for i, ui in (("I+NP", "UI+NP"), ("I+P", "UI+P")):
        a_i, b_i = systems[i]["response_s"]["alpha"], systems[i]["response_s"]["beta"]
        a_ui = systems[ui]["response_s"]["alpha"]
        assert a_i["n"] > 0 and b_i["n"] > 0 and a_ui["n"] > 0
        assert a_i["mean"] >= LATENCY_S and b_i["mean"] >= LATENCY_S   # the recogniser's share
        assert a_i["mean"] <= 1.2 * b_i["mean"]
        assert a_ui["mean"] >= 2.0 * a_i["mean"]


def test_interruptions_count_every_interaction_that_cut_the_robot_short(four_systems):
    for system, (folder, _, summary) in four_systems.items():
        records = _records(folder)
        assert summary["interruptions"] == sum(1 for r in records if r["interrupted"]), system
        if system.startswith("UI"):
            assert summary["interruptions"] == 0 and summary["alpha"] > 0, system
        else:   # greetings of people arriving while the robot greets another count too
            assert any(r["interrupted"] for r in records if r["event"] == "arrival"), system


def test_only_answers_that_cut_the_robot_short_are_tagged_interrupting(four_systems):
    for system, (folder, lines, _) in four_systems.items():
        tagged = sum(1 for line in lines if line.endswith("[interrupting]"))
        assert tagged == sum(1 for r in _records(folder) if r["interrupted"]), system
        if system.startswith("UI"):
            assert tagged == 0 and any(line.endswith("[waited for the robot]") for line in lines), system


def test_console_lines_come_in_time_order(four_systems):
    for system, (_, lines, _) in four_systems.items():
        end = next(k for k, line in enumerate(lines) if k > 0 and line.startswith("=="))
        stamped = [re.match(r"^\s*(\d+\.\d+) s ", line) for line in lines[1:end]]
        assert all(stamped), system       # every line between the header and the summary
        stamps = [float(m.group(1)) for m in stamped]
        assert len(stamps) > 20 and stamps == sorted(stamps), system


def test_nobody_is_answered_after_leaving(four_systems):
    for system, (folder, _, _) in four_systems.items():
        log = read_log(folder / "interactions.jsonl")
        left = {r["person"]: r["t_s"] for r in log if r["event"] == "presence" and r["action"] == "leave"}
        for r in log:
            if r["event"] == "utterance" and r["answered"] and r["speaker"] in left:
                # chosen while they were there; its first setpoint may follow a tick later
                assert r["selected_s"] <= left[r["speaker"]], (system, r["utterance"])
                assert r["first_setpoint_s"] <= left[r["speaker"]] + TICK_S + 1e-9, (system, r["utterance"])


@pytest.mark.parametrize("system", ["UI+NP", "UI+P"])
def test_an_uninterruptible_robot_does_not_answer_someone_who_left_while_waiting(tmp_path, system):
    # lou's thanks wait behind the answer to ann (a point to the exit, ~10 s) until he is gone
    scenario = tmp_path / "waiting.yaml"
    scenario.write_text("events:\n"
                        "  - {t: 0.5, arrive: ann, at: [0.4, 1.2, 1.3]}\n"
                        "  - {t: 0.6, arrive: lou, at: [-0.4, 1.2, 1.3]}\n"
                        "  - {t: 3.0, say: 'Where is the exit?', by: ann}\n"
                        "  - {t: 5.0, say: 'Thank you', by: lou}\n"
                        "  - {t: 6.0, leave: lou}\n"
                        "  - {t: 20.0, leave: ann}\n")
    run_demo(scenario, out_dir=tmp_path / "out", system=system, echo=None, gif=False, charge=False)
    log = read_log(tmp_path / "out" / "interactions.jsonl")
    lou = [r for r in log if r["event"] == "utterance" and r["speaker"] == "lou"]
    assert [r.get("unanswered") for r in lou] == ["left"] and not lou[0]["answered"]


def test_speaker_ratio_counts_people_who_never_spoke(tmp_path):
    scenario = tmp_path / "quiet.yaml"
    scenario.write_text("events:\n"
                        "  - {t: 0.5, arrive: ann, at: [0.4, 1.2, 1.3]}\n"
                        "  - {t: 0.6, arrive: ben, at: [-0.4, 1.2, 1.3]}\n"
                        "  - {t: 3.0, say: 'Where is the exit?', by: ann}\n"
                        "  - {t: 6.0, leave: ben}\n"
                        "  - {t: 8.0, say: 'Thank you', by: ann}\n"
                        "  - {t: 8.1, leave: ann}\n")
    run_demo(scenario, out_dir=tmp_path / "out", system="I+P", echo=None, gif=False, charge=False)
    rep = report([str(tmp_path / "out" / "interactions.jsonl")])["systems"]["I+P"]
    assert (rep["subjects"], rep["speakers"], rep["non_speakers"]) == (2, 1, 1)
    assert rep["speaker_ratio"] == pytest.approx(0.5)
    # ann started speaking 4 words / 2.5 words a second before 3.0 s, and left at 8.1 s
    assert rep["residence_s"]["mean"] == pytest.approx(8.1 - (3.0 - 4 / 2.5))
    assert rep["unanswered"] == 1        # her thanks reached the selector after she had gone


def test_robot_gif_thins_over_the_whole_recording(tmp_path, robot):
    """A 45 s recording whose arm rises only in its last 3 s: the GIF's last frame shows it."""
    from PIL import Image

    from rmdb_runtime.experiments.plots import robot_gif

    t = np.arange(0.0, 45.0, 1 / 30)
    q = np.tile(robot.neutral, (t.size, 1))
    j = robot.index("shoulder_pitch_r")
    q[t > 42.0, j] = robot.upper[j]               # the right arm raised forward
    robot_gif(tmp_path / "r.gif", robot, t, q, max_frames=12)   # few frames: drawing them is slow
    with Image.open(tmp_path / "r.gif") as gif:
        n = gif.n_frames
        gif.seek(0)
        first = np.asarray(gif.convert("L"), dtype=float)
        gif.seek(n - 1)
        last = np.asarray(gif.convert("L"), dtype=float)
    assert n == 12
    body = slice(int(0.15 * first.shape[0]), None)   # below the time stamp, which always differs
    assert np.abs(last[body] - first[body]).max() > 50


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
    assert "robot:" in r.stdout and "response time (end of speech" in r.stdout
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["scenario"] == "crowd"
    # the demo charges its computation and the recogniser to simulated time: no 0 ms answers
    assert summary["clock"] == "charged" and summary["charged_compute_s"] > 0
    assert summary["response_s"]["p50"] > 0.1
    r = rmdb("report", str(out / "interactions.jsonl"), "--json", str(tmp_path / "r.json"), "--plots", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "response_by_system.png").exists()


def test_warm_up_compiles_the_charged_paths_outside_the_charged_clock(tmp_path):
    """rmdb demo charges computation to the virtual clock: first-call compilation must not be
    charged, so the warm-up runs before charging begins and leaves every synthesis cheap."""
    import asyncio
    import time

    from rmdb_runtime.daemon.app import Runtime
    from rmdb_runtime.daemon.warm_up import warm_up_compute
    from rmdb_runtime.experiments.demo import configure_demo

    rt = Runtime(configure_demo(None, "I+P", tmp_path, tmp_path), clock_speed=None, charge_compute=True)
    warm = asyncio.run(warm_up_compute(rt))
    assert rt.clock.charge_compute and rt.clock.charged_s == 0.0   # nothing charged, charging back on
    names = rt.library.names()
    assert warm["gestures"] == len(names) > 0 and warm["warm_up_s"] > 0
    took_s = {}
    for name in names:
        c0 = time.thread_time()
        rt.library.synthesize(name)
        took_s[name] = time.thread_time() - c0
    assert max(took_s.values()) < 0.05, took_s


def test_the_virtual_clock_hands_utterances_over_after_the_configured_latency_model(tmp_path):
    """speech.virtual_latency: heard = end of speech + base_s + per_speech_s x length (frozen
    clock, so nothing else moves time); a fixed speech.virtual_latency_s overrides it."""
    scenario = tmp_path / "two.yaml"
    scenario.write_text("name: two\nduration_s: 12\nevents:\n"
                        "  - {t: 0.5, arrive: amy, at: [0.0, 1.2, 1.5]}\n"
                        "  - {t: 3.0, say: Hello, by: amy, lasts: 0.5}\n"
                        "  - {t: 8.0, say: Where is the bathroom, by: amy, lasts: 3.0}\n")
    for overrides, expected_s in (
            ({"speech.virtual_latency": {"base_s": 0.25, "per_speech_s": 0.2}}, [0.25 + 0.1, 0.25 + 0.6]),
            ({"speech.virtual_latency_s": 0.4}, [0.4, 0.4])):
        folder = tmp_path / str(len(overrides) + len(str(overrides)))
        folder.mkdir()
        summary = run_demo(scenario, config_copy(folder, overrides), out_dir=folder / "report", system="I+P",
                           echo=None, gif=False, charge=False)
        utt = [r for r in read_log(folder / "report" / "interactions.jsonl") if r["event"] == "utterance"]
        assert [r["heard_s"] - r["utterance_end_s"] for r in utt] == pytest.approx(expected_s, abs=1e-9)
        assert [r["utterance_end_s"] - r["utterance_start_s"] for r in utt] == pytest.approx([0.5, 3.0])
        for r, latency_s in zip(utt, expected_s):   # the robot answers after the hand-over, within a few ticks
            assert latency_s - 1e-9 <= r["response_s"] <= latency_s + 6 * TICK_S
        assert summary["recogniser_latency"] == (overrides.get("speech.virtual_latency")
                                                 or {"fixed_s": overrides["speech.virtual_latency_s"]})


@pytest.mark.parametrize("speed", ["-1", "nan", "inf"])
def test_a_demo_speed_that_is_no_pace_is_refused(speed):
    bad = rmdb("demo", "--speed", speed, "--no-gif")
    assert bad.returncode == 2 and "--speed must be a non-negative number" in bad.stderr
