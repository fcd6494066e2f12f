"""The Runtime's public API: what the demo, the benches and the tests drive it through."""

import asyncio

import pytest

from rmdb_runtime.daemon.control import RequestError
from rmdb_runtime.errors import GestureError

from conftest import start_runtime, stop_runtime, write_config


def test_hear_person_at_and_leave_show_in_the_subscribed_records(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        assert rt.ready.is_set()
        records = []
        unsubscribe = rt.subscribe(records.append)
        assert await rt.person_at("amy", [0.5, 1.2, 1.5]) is True
        assert await rt.person_at("amy", [0.4, 1.2, 1.5]) is False
        await rt.clock.sleep(3.0)
        rec = await rt.hear("what is your name", speaker="amy")
        queued = await rt.hear("how old are you", speaker="amy", wait=False)
        await rt.clock.sleep(1.0)
        assert await rt.leave("amy") is True
        unsubscribe()
        await rt.hear("hello")
        people = rt.people
        await stop_runtime(rt, task)
        return records, rec, queued, people

    records, rec, queued, people = asyncio.run(main())
    assert rec["rule"] == "name.WhatYourName" and rec["speaker"] == "amy"
    assert rec["speaker_position_m"] == [0.4, 1.2, 1.5]
    assert queued == {"queued": True}
    events = [(r["event"], r.get("action") or r.get("rule")) for r in records]
    assert events[0] == ("presence", "arrive") and events[-1] == ("presence", "leave")
    assert ("utterance", "identity.HowOldAreYou") in events
    assert not any(r["event"] == "utterance" and r["utterance"] == "hello" for r in records)
    assert people == {}


def test_annotations_are_written_into_every_record(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        rt.annotate(lambda rec: {"system": "I+P"})
        seen = []
        rt.subscribe(seen.append)
        await rt.hear("what is your name", at=[0.4, 1.2, 1.5])
        await stop_runtime(rt, task)
        return seen

    seen = asyncio.run(main())
    assert seen and all(r["system"] == "I+P" for r in seen)
    import json

    logged = [json.loads(line) for line in (tmp_path / "interactions.jsonl").read_text().splitlines()]
    assert all(r["system"] == "I+P" for r in logged)


def test_gesture_stop_and_status_with_commanded_and_measured_state(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        played = await rt.gesture("YES", {"repeats": 1}, wait=True)
        with pytest.raises(GestureError):
            await rt.gesture("NO_SUCH_GESTURE")
        rt.stop("test")
        status = rt.status()
        with pytest.raises(RequestError, match="emotion"):
            await rt.say("hi", "grumpy")
        await stop_runtime(rt, task)
        return played, status

    played, status = asyncio.run(main())
    assert played["gesture"] == "YES" and played["outcome"] == "completed"
    assert status["executor"]["holding"] and status["executor"]["hold_reason"] == "test"
    commanded, measured = status["executor"]["commanded"], status["driver"]["measured"]
    assert set(commanded) == set(measured) and "neck" in commanded    # the mock measures
    assert sum(len(v) for v in commanded.values()) == 42
    assert status["planner"] == "inline"                              # virtual clock


def test_shutdown_eases_to_neutral_and_run_returns(tmp_path):
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        await rt.gesture("SPREAD_BOTH")
        await rt.clock.sleep(0.5)
        rt.shutdown()
        code = await asyncio.wait_for(task, 60)
        return code, rt

    code, rt = asyncio.run(main())
    assert code == 0
    assert abs(rt.executor.position - rt.robot.neutral).max() < 1e-6
