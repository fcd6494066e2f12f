"""`rmdb bench console`: what the web operator console costs the executor, and how fast it is.

One daemon (the Runtime `rmdb run` builds, mock driver, real clock, console on a loopback
port) runs in this process; the client runs in its own process (bench/console_client.py):
Debian's chromium with the console page (`--client browser`) or a bare WebSocket reader of
the stream (`--client ws`).

1. ticks: segments without and with the client connected alternate (so machine noise falls
   on both alike) while a gesture is interrupted every INTERRUPT_EVERY_S through the Runtime's
   API; per-tick lateness of each condition, pooled over its segments.
2. clicks (browser): the Play button is clicked with the robot at rest; latency from the
   click (the page's epoch time) to the first setpoint of the gesture (the first frame the
   mock driver was sent in which the gesture's channels move), p50/p95/max.
   The same is timed for the gesture command sent on the control socket (from a thread of
   this process), to tell the console's share from the executor's own (its transition
   look-ahead of `executor.plan_lookahead_ticks` and the tick phase).
3. stream (--stream-minutes): the page stays open while gestures are interrupted as in 1
   (so it renders); joints messages received against the 30 Hz expected, the largest gap
   between two, stream closes and server-side drops.
`--client-nice N`: the client (and its chromium) runs at niceness N (e.g. 19), as a
lab should run an operator's browser on the robot's PC (software rendering otherwise takes
the daemon's cores).
`--realtime-ab PRIORITY`: the tick segments also alternate the daemon's loop between the
normal scheduler and SCHED_FIFO PRIORITY (daemon/realtime.py, as executor.realtime_priority
does), so the four conditions (without / with the client, x normal / real-time) share the
machine's noise; without it the loop runs as executor.realtime_priority says
(`--realtime-priority`, default 0 here).
The client's CPU (the browser's processes) is measured in every segment with it.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..config import load_config
from ..daemon import realtime
from ..daemon.app import Runtime
from ..errors import RmdbError

INTERRUPT_EVERY_S = 0.5
DRAIN_S = 5.0                # after a stream run, at rest, before counting what never arrived
SEGMENT_S = 5.0
CLICK_GESTURE = "BYEBYE"
CLICK_SETTLE_S = 0.3         # the robot at rest this long before a click
CLICK_TIMEOUT_S = 5.0
READY_TIMEOUT_S = 120.0
P99_GOAL_MS = 0.5
CLICK_P95_GOAL_MS = 100.0


def _pcts_ms(values_s) -> dict:
    a = np.asarray(values_s, dtype=float) * 1e3
    if a.size == 0:
        return {"n": 0}
    p50, p95, p99, top = np.percentile(a, (50, 95, 99, 100))
    return {"n": int(a.size), "p50": float(p50), "p95": float(p95), "p99": float(p99), "max": float(top)}


class Client:
    """The client process, one command line and one JSON reply at a time."""

    def __init__(self, proc):
        self.proc = proc

    @classmethod
    async def start(cls, url: str, mode: str, nice: int = 0) -> "Client":
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "rmdb_runtime.bench.console_client", url, mode, str(nice),
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE)
        client = cls(proc)
        await client._reply()
        return client

    async def ask(self, line: str) -> dict:
        self.proc.stdin.write(line.encode() + b"\n")
        await self.proc.stdin.drain()
        reply = await self._reply()
        if "error" in reply:
            raise RuntimeError(f"console client: {line}: {reply['error']}")
        return reply

    async def _reply(self) -> dict:
        line = await asyncio.wait_for(self.proc.stdout.readline(), READY_TIMEOUT_S)
        if not line:
            raise RuntimeError("the console client ended")
        return json.loads(line)

    async def quit(self) -> None:
        if self.proc.returncode is None:
            self.proc.stdin.write(b"quit\n")
            await self.proc.stdin.drain()
            try:
                await asyncio.wait_for(self.proc.wait(), 30)
            except TimeoutError:
                self.proc.kill()
                await self.proc.wait()


def bench_config(config_path, tmp: Path, realtime_priority: int = 0):
    """The config with the console on a free loopback port, a private socket, no idle rules,
    the loop's scheduling as given."""
    cfg = load_config(config_path)
    return dataclasses.replace(
        cfg, console=dataclasses.replace(cfg.console, listen="127.0.0.1:0"),
        executor=dataclasses.replace(cfg.executor, realtime_priority=realtime_priority),
        control=dataclasses.replace(cfg.control, socket_path=tmp / "control.sock"),
        rules=dataclasses.replace(cfg.rules, idle_s=1e6), interactions_path=None)


async def _interrupt(rt: Runtime) -> None:
    rng = np.random.default_rng(0)
    names = [n for n in rt.library.names() if rt.library.layer_of(n) == "gesture"]
    while True:
        try:
            await rt.gesture(names[rng.integers(len(names))])
        except RmdbError:
            pass   # a refused gesture (a self-collision) is the daemon's answer, not the bench's failure
        await asyncio.sleep(INTERRUPT_EVERY_S)


def _segment_lateness(rt: Runtime, n0: int, n1: int) -> np.ndarray:
    st = rt.executor.stats
    window = st.lateness_s.size
    return st.lateness_s[np.arange(max(n0, n1 - window), n1) % window].copy()


def _conditions(realtime_ab: int) -> list[tuple[str, bool, int]]:
    """(name, client open, loop's SCHED_FIFO priority or 0) in the order the segments rotate."""
    out = [("without", False, 0), ("with", True, 0)]
    if realtime_ab:
        out += [("without_rt", False, realtime_ab), ("with_rt", True, realtime_ab)]
    return out


async def _ticks(rt: Runtime, client: Client, seconds: float, realtime_ab: int = 0) -> dict:
    conditions = _conditions(realtime_ab)
    late = {name: [] for name, _, _ in conditions}
    client_cpu = {name: [0.0, 0.0] for name, _, _ in conditions}   # CPU s, wall s
    load = {name: [] for name, _, _ in conditions}
    async with asyncio.TaskGroup() as tg:
        interrupter = tg.create_task(_interrupt(rt))
        elapsed = 0.0
        while elapsed < seconds:
            for name, open_, priority in conditions:
                if realtime_ab:   # this loop's thread, as the daemon does it (restored below)
                    sched = realtime.enter(priority) if priority else None
                try:
                    await client.ask("open" if open_ else "close")
                    await asyncio.sleep(1.0)   # the page's load is not measured
                    n0, c0 = rt.executor.stats.n, await client.ask("cpu")
                    await asyncio.sleep(SEGMENT_S)
                    c1 = await client.ask("cpu")
                    late[name].append(_segment_lateness(rt, n0, rt.executor.stats.n))
                finally:
                    if realtime_ab and sched is not None:
                        sched.leave()
                client_cpu[name][0] += c1["cpu_s"] - c0["cpu_s"]
                client_cpu[name][1] += c1["clock_s"] - c0["clock_s"]
                load[name].append(os.getloadavg()[0])
            elapsed += len(conditions) * SEGMENT_S
        interrupter.cancel()
    out = {name: dict(_pcts_ms(np.concatenate(late[name])),
                      client_cpu_share=client_cpu[name][0] / client_cpu[name][1],
                      loadavg_1min_mean=float(np.mean(load[name])))
           for name, _, _ in conditions}
    out["p99_delta_ms"] = out["with"]["p99"] - out["without"]["p99"]
    if realtime_ab:
        out["p99_delta_rt_ms"] = out["with_rt"]["p99"] - out["without_rt"]["p99"]
        out["realtime_priority"] = realtime_ab
    out["segment_s"] = SEGMENT_S
    return out


async def _at_rest(rt: Runtime, channels: np.ndarray) -> None:
    """Until the gesture layer has finished and the driver's frames stand still."""
    while True:
        layer = rt.executor.layer_progress().get("gesture", {})
        frames = list(rt.driver.commanded)[-int(CLICK_SETTLE_S * rt.executor.config.rate_hz):]
        if (layer.get("gesture") is None or layer.get("held")) and layer.get("pending") is None and frames \
                and all(np.array_equal(f[channels], frames[-1][1][channels]) for _t, f in frames):
            return
        await asyncio.sleep(0.1)


async def _click(rt: Runtime, client: Client) -> float:
    """The console: the page's click time, on this process' monotonic clock."""
    epoch_to_mono_s = time.time() - time.monotonic()
    return (await client.ask(f"click {CLICK_GESTURE}"))["epoch_ms"] / 1e3 - epoch_to_mono_s


async def _socket_request(rt: Runtime, client: Client) -> float:
    """The control socket, from a thread (as `rmdb gesture` would, from another process)."""
    from ..client import request

    sent_s = time.monotonic()
    await asyncio.to_thread(request, rt.config.control.socket_path, "gesture", {"name": CLICK_GESTURE})
    return sent_s


async def _first_setpoints(rt: Runtime, client: Client, n: int, send) -> dict:
    channels = rt.robot.indices(rt.library.info(CLICK_GESTURE)["channels"])
    latencies_s, missing = [], 0
    for _ in range(n):
        await _at_rest(rt, channels)
        rest = rt.driver.commanded[-1][1][channels].copy()
        click_mono_s = await send(rt, client)
        first = None
        deadline = time.monotonic() + CLICK_TIMEOUT_S
        while first is None and time.monotonic() < deadline:
            first = next((t for t, f in list(rt.driver.commanded)
                          if t >= click_mono_s and not np.array_equal(f[channels], rest)), None)
            await asyncio.sleep(0.05)
        if first is None:
            missing += 1
        else:
            latencies_s.append(first - click_mono_s)
    out = _pcts_ms(latencies_s)
    out["no_setpoint_within_s"] = {"timeout_s": CLICK_TIMEOUT_S, "clicks": missing}
    return out


async def _clicks(rt: Runtime, client: Client, n: int) -> dict:
    await client.ask("open")
    return {"console_click": await _first_setpoints(rt, client, n, _click),
            "socket_request": await _first_setpoints(rt, client, n, _socket_request),
            "plan_lookahead_ticks": rt.config.executor.plan_lookahead_ticks,
            "rate_hz": rt.config.executor.rate_hz}


async def _stream(rt: Runtime, client: Client, minutes: float) -> dict:
    await client.ask("open")
    async with asyncio.TaskGroup() as tg:
        interrupter = tg.create_task(_interrupt(rt))
        await asyncio.sleep(2.0)       # the page settles
        await client.ask("reset")
        dropped0, sent0 = rt.console.dropped, rt.console.joints_sent
        coalesced0, missed0 = rt.stream.coalesced, rt.executor.stats.missed
        c0 = await client.ask("cpu")
        t0 = time.monotonic()
        await asyncio.sleep(60.0 * minutes)
        stats = await client.ask("stats")
        c1 = await client.ask("cpu")
        sent = rt.console.joints_sent - sent0
        coalesced, missed = rt.stream.coalesced - coalesced0, rt.executor.stats.missed - missed0
        interrupter.cancel()
    elapsed_s = time.monotonic() - t0
    # the robot at rest (the page has nothing to render): what was in flight to a busy page
    # (sent, in the sockets' buffers, not yet read) arrives; what still differs was lost
    await asyncio.sleep(DRAIN_S)
    drained = await client.ask("stats")
    sent_drained = rt.console.joints_sent - sent0
    expected = elapsed_s * rt.config.console.rate_hz
    return {"minutes": elapsed_s / 60.0, "rate_hz": rt.config.console.rate_hz,
            "joints_expected": int(expected), "joints_sent": sent, "joints_received": stats["joints"],
            "received_ratio": stats["joints"] / expected, "max_gap_ms": stats["max_gap_ms"],
            # samples the stream skipped over loop stalls longer than a period (all subscribers:
            # the joints one and the panels' 5 Hz one), and the executor's missed ticks meanwhile
            "stream_coalesced": coalesced, "executor_missed": missed,
            "in_flight_at_end": sent - stats["joints"],
            "after_drain": {"drain_s": DRAIN_S, "sent": sent_drained, "received": drained["joints"],
                            "not_received": sent_drained - drained["joints"]},
            "stream_closes": stats["closes"], "server_dropped": rt.console.dropped - dropped0,
            "page_frames_rendered": stats.get("frames"),
            "client_cpu_share": (c1["cpu_s"] - c0["cpu_s"]) / (c1["clock_s"] - c0["clock_s"])}


async def _run(seconds: float, clicks: int, stream_minutes: float, mode: str, config_path,
               client_nice: int, realtime_priority: int = 0, realtime_ab: int = 0) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="rmdb-console-bench-"))
    rt = Runtime(bench_config(config_path, tmp, 0 if realtime_ab else realtime_priority))
    result: dict = {"client": mode, "client_nice": client_nice,
                    "bench_nice": os.getpriority(os.PRIO_PROCESS, 0),
                    "realtime_priority": realtime_priority, "realtime_ab": realtime_ab}
    async with asyncio.TaskGroup() as tg:
        daemon = tg.create_task(rt.run(), name="daemon")
        await asyncio.wait_for(rt.ready.wait(), READY_TIMEOUT_S)
        client = await Client.start(f"{rt.console.url}?token={rt.console.token}", mode, client_nice)
        try:
            result["scheduling"] = rt.scheduling.status()
            if seconds > 0:
                result["ticks"] = await _ticks(rt, client, seconds, realtime_ab)
            if clicks > 0 and mode == "browser":
                result["click_to_first_setpoint_ms"] = await _clicks(rt, client, clicks)
            if stream_minutes > 0:
                result["stream"] = await _stream(rt, client, stream_minutes)
        finally:
            await client.quit()
            rt.shutdown()
        await daemon
    result["executor"] = {k: rt.executor.status()[k] for k in ("ticks", "missed", "clamped_ticks")}
    result["loadavg_1_5_15"] = list(os.getloadavg())   # the machine's load: these runs share it
    return result


def run(seconds: float = 60.0, clicks: int = 30, stream_minutes: float = 0.0, mode: str = "browser",
        config_path=None, client_nice: int = 0, realtime_priority: int = 0, realtime_ab: int = 0) -> dict:
    result = asyncio.run(_run(seconds, clicks, stream_minutes, mode, config_path, client_nice,
                              realtime_priority, realtime_ab))
    goals = {}
    if "ticks" in result:
        goals[f"p99_within_{P99_GOAL_MS}ms_of_without"] = result["ticks"]["p99_delta_ms"] <= P99_GOAL_MS
        if "p99_delta_rt_ms" in result["ticks"]:
            goals[f"p99_within_{P99_GOAL_MS}ms_of_without_realtime"] = \
                result["ticks"]["p99_delta_rt_ms"] <= P99_GOAL_MS
    if "click_to_first_setpoint_ms" in result:
        goals[f"click_p95_under_{CLICK_P95_GOAL_MS:g}ms"] = \
            result["click_to_first_setpoint_ms"]["console_click"].get("p95", float("inf")) < CLICK_P95_GOAL_MS
    if "stream" in result:
        s = result["stream"]
        goals["stream_without_drops"] = s["stream_closes"] == 0 and s["server_dropped"] == 0
    result["goals"] = goals
    return result
