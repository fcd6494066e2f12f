"""`rmdb demo`: the whole system on the mock robot, driven by a scripted scenario on the
virtual clock: people arrive and leave, talk (sometimes over each other, sometimes misheard),
and the robot answers through the real pipeline (keywords, episode rules, performer,
transition planner, executor, mock pneumatic driver). It prints the conversation as it
happens and writes a report folder: the interaction log, a summary, PNG plots and a GIF.
"""

from __future__ import annotations

import asyncio
import json
import tempfile
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from ..atomic import atomic_open, atomic_write_text
from ..config import load_config
from ..errors import RmdbError
from ..paths import shipped
from .report import is_alpha, response_s, voice_response_s
from .scenario import Scenario, ScenarioEvent, load_scenario

SYSTEMS = {   # thesis chapter 6: (un)interruptible x (non-)parametric
    "UI+NP": {"interruptible": False, "parametric": False},
    "I+NP": {"interruptible": True, "parametric": False},
    "UI+P": {"interruptible": False, "parametric": True},
    "I+P": {"interruptible": True, "parametric": True},
}
DEFAULT_SCENARIO = shipped("scenarios/reception.yaml")


def configure_demo(config_path, system: str | None, out_dir: Path, sock_dir: Path):
    """The config at `config_path` as the demo runs it: virtual clock, mock robot, no sensors."""
    cfg = load_config(config_path)
    executor, rules = cfg.executor, cfg.rules
    if system is not None:
        if system not in SYSTEMS:
            raise RmdbError(f"--system: unknown {system!r}; one of {', '.join(SYSTEMS)}")
        executor = replace(executor, interruptible=SYSTEMS[system]["interruptible"])
        rules = replace(rules, parametric=SYSTEMS[system]["parametric"])
    return replace(
        cfg, clock="virtual", driver_name="mock", executor=executor, rules=rules,
        speech=replace(cfg.speech, backend="text"),
        camera=replace(cfg.camera, backend="none"),
        tts=replace(cfg.tts, backend="silent"),
        kv=replace(cfg.kv, backend="memory", snapshot_path=None),
        control=replace(cfg.control, socket_path=sock_dir / "control.sock"),
        interactions_path=out_dir / "interactions.jsonl")


def recogniser_latency_s(speech_cfg, speaking_s: float) -> float:
    """How long after an utterance ends the recogniser hands it over, on the virtual clock:
    `speech.virtual_latency_s`, or `speech.virtual_latency` (base_s + per_speech_s x length,
    measured on the live path by `rmdb bench recogniser-latency`)."""
    if speech_cfg.virtual_latency_s is not None:
        return speech_cfg.virtual_latency_s
    return speech_cfg.virtual_latency.latency_s(speaking_s)


def answer_tag(rec: dict) -> str:
    """The console's mark on an answer: it cut the robot short, or it waited its turn."""
    if rec.get("interrupted"):
        return " [interrupting]"
    if rec.get("overlapped"):
        return " [waited for the robot]"
    return ""


def timeline(scenario: Scenario, speech_cfg) -> list[tuple[float, int, str, ScenarioEvent]]:
    """(t_s, order, what, event) in time order: every scenario event at its time ("event"),
    and each utterance again when the recogniser hands it over ("heard"). Ties keep the
    script's order, a hand-over after the events of its moment."""
    items = []
    for n, ev in enumerate(scenario.events):
        items.append((ev.t_s, 2 * n, "event", ev))
        if ev.action == "say":
            items.append((ev.t_s + recogniser_latency_s(speech_cfg, ev.speaking_s), 2 * n + 1, "heard", ev))
    return sorted(items, key=lambda item: (item[0], item[1]))


async def _run(scenario: Scenario, cfg, speed: float | None, echo, system: str, charge: bool) -> dict:
    from ..daemon.app import Runtime
    from ..daemon.warm_up import warm_up_compute
    from ..drivers.mock import MockDriver

    if cfg.interactions_path.exists():
        cfg.interactions_path.unlink()
    rt = Runtime(cfg, clock_speed=speed, charge_compute=charge)
    if not isinstance(rt.driver, MockDriver):   # configure_demo chose it: its recording feeds the plots
        raise RmdbError(f"the demo runs on the mock driver, not {type(rt.driver).__name__}")
    records: list[dict] = []
    clock0 = {"t0": 0.0}

    def say(text: str) -> None:
        """A console line stamped with the simulated time it is printed at (so in order)."""
        if echo:
            echo(f"{rt.clock.now() - clock0['t0']:7.2f} s  {text}")

    def tags(rec: dict) -> dict:
        """Every record says its system; an interaction also its response times."""
        if rec["event"] == "presence":
            return {"system": system}
        return {"system": system, "response_s": response_s(rec), "voice_response_s": voice_response_s(rec)}

    def collect_and_print(rec: dict) -> None:
        if rec["event"] == "presence":
            return
        records.append(rec)
        if rec["event"] not in ("utterance", "arrival"):
            return
        if not rec.get("answered", True):
            why = "they left" if rec.get("unanswered") == "left" else "the run ended first"
            what = f"answer to {rec['speaker']}'s \"{rec['utterance']}\"" if rec["event"] == "utterance" \
                else f"greeting for {rec['speaker']}"
            say(f"robot: (no {what}: {why})")
            return
        gestures = ", ".join(f"{g['name']}" + (f"({_short(g['params'])})" if g["params"] else "")
                             for g in rec["gestures"]) or "-"
        if rec["event"] == "arrival":
            say(f"robot greets {rec['speaker']}: {rec['sentence']}  <{gestures}>{answer_tag(rec)}")
            return
        rs, vs = rec["response_s"], rec["voice_response_s"]
        timing = (f", response {rs * 1e3:.0f} ms" if rs is not None else "") + \
                 (f", voice {vs * 1e3:.0f} ms" if vs is not None else "")
        say(f"robot: {rec['sentence']}  <{gestures}>  ({rec['rule']}{timing}){answer_tag(rec)}")

    warm = await warm_up_compute(rt)   # before charging begins: compilation is not the robot's thinking
    rt.annotate(tags)
    rt.subscribe(collect_and_print)
    task = asyncio.create_task(rt.run())
    ready = asyncio.create_task(rt.ready.wait())
    await asyncio.wait({ready, task}, timeout=20.0, return_when=asyncio.FIRST_COMPLETED)
    ready.cancel()
    if task.done():
        await task
    t0 = clock0["t0"] = rt.clock.now()
    for t_s, _, what, ev in timeline(scenario, cfg.speech):
        await rt.clock.sleep_until(t0 + t_s)
        if what == "heard":   # the recogniser hands the utterance over: it ended at ev.t_s
            text = ev.heard if ev.heard is not None else ev.sentence
            await rt.hear(text, speaker=ev.person, wait=False, ended_s=t0 + ev.t_s,
                          started_s=t0 + ev.t_s - ev.speaking_s)
        elif ev.action == "arrive":
            say(f"{ev.person} arrives at ({ev.at_m[0]:+.1f}, {ev.at_m[1]:.1f}, {ev.at_m[2]:.1f}) m")
            await rt.person_at(ev.person, list(ev.at_m))
        elif ev.action == "move":
            await rt.person_at(ev.person, list(ev.at_m))
        elif ev.action == "leave":
            say(f"{ev.person} leaves")
            await rt.leave(ev.person)
        else:
            misheard = f'  (heard: "{ev.heard}")' if ev.heard is not None else ""
            say(f"{ev.person:>5}: {ev.sentence}{misheard}")
    await rt.clock.sleep_until(t0 + scenario.duration_s)
    status = rt.executor.status()
    recording = rt.driver.recording()
    rt.shutdown()
    await asyncio.wait_for(task, 120)
    return {"records": records, "executor": status, "recording": recording, "t0": t0,
            "robot": rt.robot, "checker": rt.checker, "charged_s": getattr(rt.clock, "charged_s", 0.0),
            "warm_up_s": warm["warm_up_s"]}


def _short(params: dict) -> str:
    return ", ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in list(params.items())[:3])


def summarise(records: list[dict], executor: dict, collisions: int, frames: int) -> dict:
    """The run in numbers. interruptions: interactions of any kind (arrival greetings too)
    that cut the robot's running one short; alpha: utterances that came while it performed."""
    utt = [r for r in records if r["event"] == "utterance"]

    def pct(key):
        v = np.array([r[key] for r in utt if r.get(key) is not None])
        return {"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)),
                "max": float(v.max())} if v.size else {"p50": None, "p95": None, "max": None}

    return {"interactions": len(records), "utterances": len(utt),
            "alpha": sum(1 for r in utt if is_alpha(r)),
            "interruptions": sum(1 for r in records if r.get("interrupted")),
            "unanswered": sum(1 for r in utt if not r.get("answered", True)),
            "fallbacks": sum(1 for r in utt if r["rule"] == "fallback"),
            "response_s": pct("response_s"), "voice_response_s": pct("voice_response_s"),
            "clamped_ticks": executor["clamped_ticks"], "missed_ticks": executor["missed"],
            "ticks": executor["ticks"], "frames_checked": frames, "colliding_frames": collisions}


def run_demo(scenario_path=None, config_path=None, speed: float | None = None, out_dir=None,
             system: str | None = "I+P", echo=print, gif: bool = True, charge: bool = True) -> dict:
    """Run a scenario; returns its summary. charge: the virtual clock charges the measured
    computation (keywords, rules, synthesis, planning) to simulated time, so response times
    are a robot's; False freezes time while work runs (deterministic, for tests)."""
    scenario = load_scenario(scenario_path or DEFAULT_SCENARIO)
    out = Path(out_dir) if out_dir else Path(f"demo-report-{scenario.name}")
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rmdb-demo-") as sock_dir:
        cfg = configure_demo(config_path, system, out, Path(sock_dir))
        if echo:
            echo(f"== scenario {scenario.name}: {scenario.description} ({system}, "
                 f"{'as fast as possible' if not speed else f'{speed:g}x real time'}, "
                 f"{'computation charged to' if charge else 'computation outside'} simulated time)")
        wall0 = time.perf_counter()
        res = asyncio.run(_run(scenario, cfg, speed, echo, system, charge))
        wall_s = time.perf_counter() - wall0
    rec = res["recording"]
    frames = rec["commanded"]
    colliding = int(res["checker"].collides_batch(frames).sum()) if len(frames) else 0
    summary = summarise(res["records"], res["executor"], colliding, len(frames))
    sc = cfg.speech
    summary.update({"scenario": scenario.name, "system": system, "simulated_s": scenario.duration_s,
                    "wall_s": wall_s, "report_dir": str(out),
                    "clock": "charged" if charge else "frozen", "charged_compute_s": res["charged_s"],
                    "warm_up_s": res["warm_up_s"],
                    "recogniser_latency": ({"fixed_s": sc.virtual_latency_s} if sc.virtual_latency_s is not None
                                           else asdict(sc.virtual_latency))})
    from .plots import demo_plots

    files = demo_plots(out, res["records"], rec, res["robot"], res["t0"], res["executor"], gif=gif)
    with atomic_open(out / "recording.npz", "wb") as fh:   # the mock robot's frames, to replot
        np.savez(fh, t_s=rec["t_s"] - res["t0"], commanded=rec["commanded"], channels=rec["channels"])
    summary["files"] = ["interactions.jsonl", "summary.json", "recording.npz", *files]
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    if echo:
        r = summary["response_s"]
        echo(f"== {summary['utterances']} utterances ({summary['alpha']} while the robot performed), "
             f"{summary['interactions']} interactions, {summary['interruptions']} interruptions, "
             f"{summary['unanswered']} unanswered, {summary['fallbacks']} fallbacks")
        if r["p50"] is not None:
            echo(f"   response time (end of speech to the gesture's first setpoint) p50 {r['p50'] * 1e3:.0f} ms, "
                 f"p95 {r['p95'] * 1e3:.0f} ms; {res['charged_s'] * 1e3:.0f} ms of computation charged")
        echo(f"   {summary['ticks']} ticks, {summary['missed_ticks']} missed, {summary['clamped_ticks']} clamped, "
             f"{summary['colliding_frames']} colliding frames of {summary['frames_checked']}")
        echo(f"   report: {out}/ ({', '.join(summary['files'])}); {wall_s:.1f} s wall for "
             f"{scenario.duration_s:.0f} s simulated")
    return summary
