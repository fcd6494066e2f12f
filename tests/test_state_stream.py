"""The live state stream: every topic with its documented fields, the socket's watch and
`rmdb watch`, bad arguments refused, and a subscriber that never reads dropped while the
executor keeps its deadlines (real clock, a real daemon)."""

import asyncio
import json
import socket
import time

import pytest

from rmdb_runtime.client import request, watch
from rmdb_runtime.daemon.state_stream import TOPICS

from conftest import rmdb, start_runtime, stop_runtime, wait_ready, write_config


async def _start_at_real_speed(cfg):
    """A runtime on the virtual clock at real speed: the stream samples on the wall clock, so
    a sentence being spoken lasts long enough to be sampled."""
    from rmdb_runtime.config import load_config
    from rmdb_runtime.daemon.app import Runtime

    rt = Runtime(load_config(cfg), clock_speed=1.0)
    task = asyncio.create_task(rt.run())
    await wait_ready(rt, task)
    return rt, task


async def _collect(sub, until, timeout_s=60.0):
    """Messages of `sub` until until(messages) is true."""
    got = []

    async def run():
        async for msg in sub:
            got.append(msg)
            if until(got):
                return

    try:
        await asyncio.wait_for(run(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"{len(got)} messages on {sorted(_topics(got))}: not what was awaited") from None
    return got


async def _rest(sub):
    return [m async for m in sub]


def _topics(msgs):
    return {m["topic"] for m in msgs}


def test_every_topic_streams_its_documented_fields(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await _start_at_real_speed(cfg)
        sub = rt.watch(rate_hz=30.0)
        collecting = asyncio.create_task(_collect(sub, lambda got: (
            _topics(got) == set(TOPICS)
            and any(m["topic"] == "gestures" and m["data"]["layers"]["gesture"]["gesture"] for m in got)
            and any(m["topic"] == "rule" and m["data"]["utterance"] for m in got)
            and any(m["topic"] == "speech" and m["data"]["speaking"] for m in got))))
        await rt.person_at("amy", [0.5, 1.2, 1.5])
        await rt.gesture("BYEBYE")
        rec = await rt.hear("what is your name", speaker="amy")
        msgs = await collecting
        assert not sub.closed
        sub.close()
        rest = await asyncio.wait_for(_rest(sub), 5)   # closed: the iterator ends after what was queued
        assert len(rest) <= sub.queue_len
        status = rt.status()["stream"]
        await stop_runtime(rt, task)
        return rt, msgs, rec, status

    rt, msgs, rec, status = asyncio.run(main())
    by = {}
    for m in msgs:
        assert set(m) == {"topic", "t_s", "data"} and isinstance(m["t_s"], float)
        json.dumps(m, allow_nan=False)   # strict JSON, as it goes on the wire
        by.setdefault(m["topic"], []).append(m["data"])
    joints = by["joints"][-1]
    assert len(joints["names"]) == len(joints["commanded"]) == len(joints["measured"]) == 42
    assert joints["names"][0] == rt.robot.channels[0].name
    playing = [d["layers"]["gesture"] for d in by["gestures"] if d["layers"]["gesture"]["gesture"]]
    assert playing and all(0.0 <= g["progress"] <= 1.0 and g["frames"] > 0 for g in playing)
    assert set(by["gestures"][-1]["layers"]) == set(rt.executor.layers)
    assert {"id": "amy", "position_m": [0.5, 1.2, 1.5]} in by["people"][-1]["people"]
    assert any(p["last_speaker"] == "amy" for p in by["people"])
    utt = by["utterance"][0]
    assert utt["sentence"] == "what is your name" and utt["speaker"] == "amy" and "name" in utt["keywords"]
    rule = [r for r in by["rule"] if r["utterance"] == "what is your name"][0]
    assert rule["rule"] == rec["rule"] == "name.WhatYourName" and rule["score"] == rec["score"]
    assert any(r.get("event") == "presence" for r in by["interaction"])
    assert any(s["speaking"] for s in by["speech"])
    assert any(s["emotion"] for s in by["speech"] if s["face"])
    ticks = by["ticks"][-1]
    assert ticks["ticks"] > 0 and set(ticks["lateness_ms"]) == {"p50", "p99", "max"}
    assert by["driver"][-1]["backend"] == "mock" and by["driver"][-1]["state"] == "ok"
    assert status["subscribers"] == 0 and status["dropped"] == 0


def test_a_stream_subscriber_that_does_not_read_is_dropped_not_waited_for(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        closed = []
        stuck = rt.watch(["joints"], rate_hz=30.0, queue_len=4, on_close=lambda: closed.append(1))
        reader = rt.watch(["ticks"], rate_hz=30.0)
        got = await _collect(reader, lambda got: len(got) >= 15)
        reason = await asyncio.wait_for(stuck.wait_closed(), 5)
        status = rt.status()["stream"]
        reader.close()
        await stop_runtime(rt, task)
        return got, reason, closed, status, stuck

    got, reason, closed, status, stuck = asyncio.run(main())
    assert len(got) >= 15
    assert reason.startswith("slow subscriber") and closed == [1] and stuck.closed
    assert status["dropped"] == 1 and status["subscribers"] == 1


def test_watch_refuses_bad_arguments_naming_the_key(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        replies = [await rt.control.handle_line(json.dumps(req).encode()) for req in (
            {"cmd": "watch", "topics": ["joints", "nope"]},
            {"cmd": "watch", "rate_hz": 1000},
            {"cmd": "watch", "rate_hz": "fast"},
            {"cmd": "watch", "queue_len": 0},
            {"cmd": "watch", "topics": "joints"},
            {"cmd": "watch", "rate_hz": 5, "args": {"rate_hz": 5}},
            {"cmd": "watch", "rate_hz": 5, "topics": ["ticks"]},   # beside cmd: accepted
        )]
        status = rt.status()["stream"]
        await stop_runtime(rt, task)
        return replies, status

    replies, status = asyncio.run(main())
    *bad, good = replies
    assert [r["ok"] for r in bad] == [False] * 6
    assert "'nope'" in bad[0]["error"]["message"] and bad[0]["error"]["code"] == "bad_params"
    assert "'rate_hz'" in bad[1]["error"]["message"] and "'rate_hz'" in bad[2]["error"]["message"]
    assert "'queue_len'" in bad[3]["error"]["message"] and "'topics'" in bad[4]["error"]["message"]
    assert bad[5]["error"]["code"] == "bad_request"
    assert good["ok"] and good["result"]["topics"] == ["ticks"] and good["result"]["rate_hz"] == 5
    assert status["subscribers"] == 0   # handle_line cannot carry a stream: it was closed


@pytest.mark.realclock
def test_rmdb_watch_prints_the_stream_and_a_stuck_socket_reader_is_dropped_while_the_executor_keeps_its_deadlines(
        real_daemon):
    d = real_daemon()
    out = rmdb("--socket", str(d.sock), "watch", "--topics", "joints,ticks", "--rate-hz", "10", "--count", "6")
    assert out.returncode == 0, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(lines) == 6 and {m["topic"] for m in lines} == {"joints", "ticks"}

    healthy = watch(d.sock, ["ticks"], 30.0)
    assert next(healthy)["topics"] == ["ticks"]

    def window(seconds):
        """`seconds` of the healthy stream while gestures are asked every half second."""
        seen = []
        for _ in range(int(2 * seconds)):
            seen += [next(healthy) for _ in range(15)]
            d.request("gesture", {"name": "SPREAD_BOTH"})
        return seen

    baseline = window(3)   # the same load without the stuck reader: this machine's own noise
    stuck = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stuck.connect(str(d.sock))
    stuck.sendall(b'{"cmd": "watch", "rate_hz": 30, "queue_len": 16}\n')   # and never reads
    seen, deadline = [], time.monotonic() + 30
    while d.status()["control"]["watch_dropped"] < 1:
        assert time.monotonic() < deadline, "the stuck subscriber was never dropped"
        seen += window(0.5)
    seen += window(1)   # and a second more after the drop
    st = d.status()
    healthy.close()
    assert st["stream"]["dropped"] == 1 and st["control"]["watching"] == 1   # the healthy one stays

    def figures(msgs):
        first, last = msgs[0], msgs[-1]
        ticks = last["data"]["ticks"] - first["data"]["ticks"]
        return ticks, last["data"]["missed"] - first["data"]["missed"], ticks / (last["t_s"] - first["t_s"])

    # a daemon that waited for the stuck reader would stop ticking; the executor kept its rate
    # and missed no more ticks than it does on this shared 2-core machine anyway
    ticks, missed, rate_hz = figures(seen)
    base_ticks, base_missed, base_rate_hz = figures(baseline)
    assert rate_hz > 0.9 * min(30.0, base_rate_hz), (rate_hz, base_rate_hz)
    assert all(b["data"]["ticks"] > a["data"]["ticks"] for a, b in zip(seen[::15], seen[15::15]))   # no gap
    assert missed / ticks <= base_missed / base_ticks + 0.03, (missed, ticks, base_missed, base_ticks)
    stuck.settimeout(5)   # the daemon closed it: what was buffered, then end of stream
    while stuck.recv(1 << 20):
        pass
    stuck.close()
    assert request(d.sock, "ping")["ok"]
    d.alive()



def test_a_subscriber_at_the_tick_rate_gets_a_sample_every_period_through_jitter_and_short_stalls():
    """The sampler waits for the mid-slack moment nearest each due time. It waited for the
    first one after it: a tick later than the one before, or a loop stall shorter than a
    period, pushed a tick-rate subscriber's sample a whole period on and lost it (90 % of
    30 Hz here on the old code; 96.6 % measured to a browser). A stall of a period or more
    loses samples (no late burst of them) and counts them as coalesced."""
    import random

    from rmdb_runtime.daemon.state_stream import StateStream

    period_s, seconds = 1.0 / 30.0, 5.0
    lateness_s = [random.Random(k).uniform(0.0, 0.015) for k in range(int(2 * seconds / period_s))]
    t0 = time.monotonic()

    def tick_phase():   # each tick late by 0-15 ms (a loaded machine)
        k = int((time.monotonic() - t0) // period_s)
        return t0 + k * period_s + lateness_s[k], period_s

    async def main() -> tuple[int, int]:
        stream = StateStream(lambda topics: {t: {} for t in topics}, time.monotonic, 30.0, tick_phase)
        sub = stream.subscribe(["joints"], rate_hz=30.0)
        got = 0

        async def count():
            nonlocal got
            async for _msg in sub:
                got += 1

        async def stalls():   # the loop blocked 0-50 ms every 50-300 ms
            rng = random.Random(1)
            while True:
                await asyncio.sleep(rng.uniform(0.05, 0.3))
                time.sleep(rng.uniform(0.0, 0.05))

        async with asyncio.TaskGroup() as tg:
            tasks = [tg.create_task(stream.run()), tg.create_task(count()), tg.create_task(stalls())]
            await asyncio.sleep(seconds)
            for task in tasks:
                task.cancel()
        return got, stream.coalesced

    got, coalesced = asyncio.run(main())
    expected = seconds / period_s
    assert got + coalesced >= expected - 2, (got, coalesced)   # every period sampled or counted
    assert got >= 0.95 * expected, (got, coalesced)
