"""The daemon's metrics: Prometheus text that prometheus_client's own parser reads, with the
ticks, the lateness histogram, plans by method and interactions by rule of what it just did."""

import asyncio
import sys

from prometheus_client.parser import text_string_to_metric_families

from conftest import REPO, stop_runtime, wait_ready, write_config


def _samples(text):
    out = {}
    for fam in text_string_to_metric_families(text):
        for s in fam.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def test_metrics_after_the_daemon_played_gestures_and_answered(tmp_path):
    from rmdb_runtime.config import load_config
    from rmdb_runtime.daemon.app import Runtime

    # the real clock, its control socket; transitions planned in a thread (this test process
    # spawns no planner process), a short ease at shutdown
    cfg = write_config(tmp_path, **{"executor.planner": "thread", "executor.shutdown_ease_s": 0.1})

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        await wait_ready(rt, task)
        await rt.gesture("BYEBYE", wait=True)
        await rt.gesture("SPREAD_BOTH")
        rec = await rt.hear("what is your name")
        reply = await rt.control.handle_line(b'{"cmd": "metrics"}')
        status = rt.status()["executor"]
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "rmdb_runtime.cli", "--socket", str(rt.control.path), "metrics", cwd=REPO,
            stdout=asyncio.subprocess.PIPE)
        cli_text, _ = await proc.communicate()
        await stop_runtime(rt, task)
        return rec, reply, status, proc.returncode, cli_text.decode()

    rec, reply, status, code, cli_text = asyncio.run(main())
    assert reply["ok"] and reply["result"]["content_type"].startswith("text/plain")
    s = _samples(reply["result"]["text"])

    ticks = s[("rmdb_executor_ticks_total", ())]
    assert 0 < ticks <= status["ticks"]
    assert s[("rmdb_executor_missed_ticks_total", ())] <= status["missed"]
    inf = s[("rmdb_executor_tick_lateness_seconds_bucket", (("le", "+Inf"),))]
    assert inf == s[("rmdb_executor_tick_lateness_seconds_count", ())] == ticks   # every tick, once
    assert s[("rmdb_executor_tick_compute_seconds_count", ())] == ticks
    les = sorted((float(dict(k[1])["le"]), v) for k, v in s.items()
                 if k[0] == "rmdb_executor_tick_lateness_seconds_bucket")
    assert all(a[1] <= b[1] for a, b in zip(les, les[1:]))   # cumulative
    late = s[("rmdb_executor_tick_lateness_seconds_bucket", (("le", repr(1 / 30)),))]
    assert inf - late <= s[("rmdb_executor_missed_ticks_total", ())]   # later than a period: missed
    plans = {dict(k[1])["method"]: v for k, v in s.items() if k[0] == "rmdb_executor_plans_total"}
    assert sum(plans.values()) >= 2 and set(plans) <= {"blend", "direct", "rrt", "failed"}
    assert s[("rmdb_executor_planning_seconds_count", ())] == sum(plans.values())
    assert s[("rmdb_interactions_total", (("rule", rec["rule"]),))] == 1
    assert s[("rmdb_driver_up", ())] == 1.0 and s[("rmdb_driver_reconnects_total", ())] == 0
    # every tick writes one frame; a StallGuard's keep-alive frames (the tick loop stalled on a
    # loaded machine) are written too and counted apart
    hold = s[("rmdb_driver_frames_total", (("outcome", "hold"),))]
    assert s[("rmdb_driver_frames_total", (("outcome", "written"),))] == ticks + hold
    assert ("rmdb_executor_clamped_channels_total", (("limit", "velocity"),)) in s
    assert code == 0 and _samples(cli_text)[("rmdb_executor_ticks_total", ())] >= ticks
