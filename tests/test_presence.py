"""PresenceTracker: the one place people arrive, move, leave and speak."""

import asyncio
from types import SimpleNamespace

import numpy as np

from rmdb_runtime.clock import VirtualClock
from rmdb_runtime.daemon.interaction_log import InteractionLog
from rmdb_runtime.daemon.presence import PresenceTracker

from conftest import start_runtime, stop_runtime, write_config


class FakeStore:
    def __init__(self):
        self.values = {}
        self.writes = 0

    async def set_json(self, key, value):
        self.values[key] = value
        self.writes += 1

    async def set(self, key, value):
        self.values[key] = value


def tracker():
    log, events = InteractionLog(None), []
    presence = PresenceTracker(VirtualClock(), log, lambda e: events.append(e) or True)
    presence.store = FakeStore()
    return presence, log, events


def detection(speaker=None, **people):
    return SimpleNamespace(people=[SimpleNamespace(id=pid, position_m=np.array(pos))
                                   for pid, pos in people.items()], speaker=speaker)


def presence_records(log):
    return [(r["person"], r["action"]) for r in log.records if r["event"] == "presence"]


def test_a_commanded_arrival_is_logged_greeted_and_published():
    async def main():
        presence, log, events = tracker()
        assert await presence.person_at("amy", (0.5, 1.2, 1.5)) is True
        assert await presence.person_at("amy", (0.6, 1.2, 1.5)) is False   # a move
        return presence, log, events

    presence, log, events = asyncio.run(main())
    assert presence_records(log) == [("amy", "arrive")]
    assert [(e.kind, e.newcomer.id) for e in events] == [("arrival", "amy")]
    assert presence.store.values["people"] == [{"id": "amy", "position_m": [0.6, 1.2, 1.5]}]
    assert presence.store.writes == 2          # the move is republished too


def test_a_camera_arrival_is_logged_and_greeted_like_a_commanded_one():
    async def main():
        presence, log, events = tracker()
        presence.on_detection(detection(person1=(0.3, 1.2, 1.4)))
        publisher = asyncio.create_task(presence.run())
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        publisher.cancel()
        return presence, log, events

    presence, log, events = asyncio.run(main())
    assert presence_records(log) == [("person1", "arrive")]
    assert [(e.kind, e.newcomer.id) for e in events] == [("arrival", "person1")]
    assert presence.store.values["people"][0]["id"] == "person1"


def test_a_camera_move_beyond_the_threshold_is_republished_a_small_one_is_not():
    async def main():
        presence, log, events = tracker()
        publisher = asyncio.create_task(presence.run())
        writes = []
        for x in (0.3, 0.31, 0.6):       # arrives; moves 1 cm (not news); moves 30 cm
            presence.on_detection(detection(person1=(x, 1.2, 1.4)))
            for _ in range(3):
                await asyncio.sleep(0)
            writes.append(presence.store.writes)
        publisher.cancel()
        return presence, log, writes

    presence, log, writes = asyncio.run(main())
    assert writes == [1, 1, 2]
    assert presence.store.values["people"][0]["position_m"] == [0.6, 1.2, 1.4]
    assert presence_records(log) == [("person1", "arrive")]             # moves are not arrivals


def test_leaving_is_logged_by_command_and_by_the_camera_losing_sight():
    async def main():
        presence, log, events = tracker()
        await presence.person_at("amy", (0.5, 1.2, 1.5))
        presence.on_detection(detection(person1=(0.3, 1.2, 1.4)))
        assert await presence.leave("amy") is True
        assert await presence.leave("amy") is False
        presence.on_detection(detection())                    # the camera sees nobody now
        return presence, log

    presence, log = asyncio.run(main())
    assert presence_records(log) == [("amy", "arrive"), ("person1", "arrive"), ("amy", "leave"),
                                     ("person1", "leave")]
    assert presence.people == {}


def test_the_speaker_is_the_one_at_the_microphone_else_the_last_to_speak():
    async def main():
        presence, log, events = tracker()
        await presence.person_at("amy", (0.5, 1.2, 1.5))
        presence.spoke("amy")
        first = presence.speaker().id
        presence.on_detection(detection(speaker="person1", person1=(0.3, 1.2, 1.4)))
        return first, presence.speaker().id, events

    first, now, events = asyncio.run(main())
    assert first == "amy" and now == "person1"
    assert events[-1].kind == "speaker" and events[-1].speaker.id == "person1"


def test_arrivals_are_logged_and_greeted_the_same_on_all_three_paths(tmp_path):
    """Camera detections, `person` commands and `hear --speaker-at` all greet a newcomer."""
    cfg = write_config(tmp_path, clock="virtual")

    async def main():
        rt, task = await start_runtime(cfg)
        records = []
        rt.subscribe(records.append)
        rt.presence.on_detection(detection(person1=(0.3, 1.2, 1.4)))
        await rt.clock.sleep(3.0)
        await rt.person_at("amy", [0.9, 1.2, 1.2])
        await rt.clock.sleep(3.0)
        reply = await rt.hear("what is your name", speaker="bob", at=[-0.9, 1.2, 1.2])
        stored = await rt.kv.get_json("people")
        await stop_runtime(rt, task)
        return records, reply, stored

    records, reply, stored = asyncio.run(main())
    for pid in ("person1", "amy", "bob"):
        assert {"event": "presence", "person": pid, "action": "arrive"}.items() <= \
            next(r for r in records if r.get("person") == pid).items()
        greeting = [r for r in records if r["event"] == "arrival" and r["speaker"] == pid]
        assert greeting and greeting[0]["rule"] == "greetings.GreetNewcomer", pid
    assert reply["rule"] == "name.WhatYourName" and reply["speaker"] == "bob"
    assert {p["id"] for p in stored} == {"person1", "amy", "bob"}
