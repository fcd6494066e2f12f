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
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from ..config import load_config
from ..errors import RmdbError
from ..paths import shipped
from .report import response_s
from .scenario import Scenario, load_scenario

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


async def _run(scenario: Scenario, cfg, speed: float | None, echo, system: str) -> dict:
    from ..daemon.app import Runtime
    from ..drivers.mock import MockDriver

    if cfg.interactions_path.exists():
        cfg.interactions_path.unlink()
    rt = Runtime(cfg, clock_speed=speed)
    if not isinstance(rt.driver, MockDriver):   # configure_demo chose it: its recording feeds the plots
        raise RmdbError(f"the demo runs on the mock driver, not {type(rt.driver).__name__}")
    records: list[dict] = []
    clock0 = {"t0": 0.0}

    def tags(rec: dict) -> dict:
        """Every record says its system; an interaction also its response time."""
        if rec["event"] == "presence":
            return {"system": system}
        return {"system": system, "response_s": response_s(rec)}

    def collect_and_print(rec: dict) -> None:
        if rec["event"] == "presence":
            return
        records.append(rec)
        rs = rec["response_s"]
        if echo and rec["event"] == "utterance":
            gestures = ", ".join(f"{g['name']}" + (f"({_short(g['params'])})" if g["params"] else "")
                                 for g in rec["gestures"]) or "-"
            flag = " [interrupting]" if rec["overlapped"] else ""
            echo(f"{rec['utterance_end_s'] - clock0['t0']:7.2f} s  {rec['speaker'] or '?':>5}: {rec['utterance']}")
            echo(f"{'':11}robot: {rec['sentence']}  <{gestures}>  ({rec['rule']}, "
                 f"response {rs * 1e3:.0f} ms){flag}" if rs is not None else f"{'':11}robot: {rec['sentence']}")
        elif echo and rec["event"] == "arrival":
            echo(f"{'':11}robot greets {rec['speaker']}: {rec['sentence']}")

    rt.annotate(tags)
    rt.subscribe(collect_and_print)
    task = asyncio.create_task(rt.run())
    ready = asyncio.create_task(rt.ready.wait())
    await asyncio.wait({ready, task}, timeout=20.0, return_when=asyncio.FIRST_COMPLETED)
    ready.cancel()
    if task.done():
        await task
    t0 = clock0["t0"] = rt.clock.now()
    for ev in scenario.events:
        await rt.clock.sleep_until(t0 + ev.t_s)
        if ev.action == "arrive" or ev.action == "move":
            if echo and ev.action == "arrive":
                echo(f"{ev.t_s:7.2f} s  {ev.person} arrives at ({ev.at_m[0]:+.1f}, {ev.at_m[1]:.1f}, {ev.at_m[2]:.1f}) m")
            await rt.person_at(ev.person, list(ev.at_m))
        elif ev.action == "leave":
            if echo:
                echo(f"{ev.t_s:7.2f} s  {ev.person} leaves")
            await rt.leave(ev.person)
        else:
            text = ev.heard if ev.heard is not None else ev.sentence
            await rt.hear(text, speaker=ev.person, wait=False)
    await rt.clock.sleep_until(t0 + scenario.duration_s)
    status = rt.executor.status()
    recording = rt.driver.recording()
    rt.shutdown()
    await asyncio.wait_for(task, 120)
    return {"records": records, "executor": status, "recording": recording, "t0": t0,
            "robot": rt.robot, "checker": rt.checker}


def _short(params: dict) -> str:
    return ", ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in list(params.items())[:3])


def summarise(records: list[dict], executor: dict, collisions: int, frames: int) -> dict:
    utt = [r for r in records if r["event"] == "utterance"]
    rs = np.array([r["response_s"] for r in utt if r.get("response_s") is not None])
    pct = (lambda q: float(np.percentile(rs, q)) if rs.size else None)
    return {"interactions": len(records), "utterances": len(utt),
            "interruptions": sum(1 for r in utt if r["overlapped"]),
            "fallbacks": sum(1 for r in utt if r["rule"] == "fallback"),
            "response_s": {"p50": pct(50), "p95": pct(95), "max": float(rs.max()) if rs.size else None},
            "clamped_ticks": executor["clamped_ticks"], "missed_ticks": executor["missed"],
            "ticks": executor["ticks"], "frames_checked": frames, "colliding_frames": collisions}


def run_demo(scenario_path=None, config_path=None, speed: float | None = None, out_dir=None,
             system: str | None = "I+P", echo=print, gif: bool = True) -> dict:
    scenario = load_scenario(scenario_path or DEFAULT_SCENARIO)
    out = Path(out_dir) if out_dir else Path(f"demo-report-{scenario.name}")
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rmdb-demo-") as sock_dir:
        cfg = configure_demo(config_path, system, out, Path(sock_dir))
        if echo:
            echo(f"== scenario {scenario.name}: {scenario.description} ({system}, "
                 f"{'as fast as possible' if not speed else f'{speed:g}x real time'})")
        wall0 = time.perf_counter()
        res = asyncio.run(_run(scenario, cfg, speed, echo, system))
        wall_s = time.perf_counter() - wall0
    rec = res["recording"]
    frames = rec["commanded"]
    colliding = int(res["checker"].collides_batch(frames).sum()) if len(frames) else 0
    summary = summarise(res["records"], res["executor"], colliding, len(frames))
    summary.update({"scenario": scenario.name, "system": system, "simulated_s": scenario.duration_s,
                    "wall_s": wall_s, "report_dir": str(out)})
    from .plots import demo_plots

    files = demo_plots(out, res["records"], rec, res["robot"], res["t0"], res["executor"], gif=gif)
    summary["files"] = ["interactions.jsonl", "summary.json", *files]
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    if echo:
        r = summary["response_s"]
        echo(f"== {summary['utterances']} utterances, {summary['interactions']} interactions, "
             f"{summary['interruptions']} interruptions, {summary['fallbacks']} fallbacks")
        if r["p50"] is not None:
            echo(f"   response time p50 {r['p50'] * 1e3:.0f} ms, p95 {r['p95'] * 1e3:.0f} ms")
        echo(f"   {summary['ticks']} ticks, {summary['missed_ticks']} missed, {summary['clamped_ticks']} clamped, "
             f"{summary['colliding_frames']} colliding frames of {summary['frames_checked']}")
        echo(f"   report: {out}/ ({', '.join(summary['files'])}); {wall_s:.1f} s wall for "
             f"{scenario.duration_s:.0f} s simulated")
    return summary
