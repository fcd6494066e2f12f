"""The control socket's commands: each checks its JSON arguments at the wire and calls the
Runtime's public API (so the socket, the demo and the tests drive the same methods). Each
declares the arguments it reads (`takes`); any other key is refused naming it, so a typo or a
misplaced key is never ignored silently.

    ping      {}                                         -> {"pid"}
    status    {}                                         -> the daemon's status
    gesture   {"name", "params"?, "layer"?, "wait"?}     -> what plays, and its outcome with wait
    gestures  {}                                         -> the library's gestures and rejects
    stop      {}                                         -> {"holding": true}
    resume    {}                                         -> {"resumed": bool} (lifts a hold)
    shutdown  {}                                         -> {"shutting_down": true}
    hear      {"sentence", "speaker"?, "speaker_at"?, "wait"?} -> the interaction record
    person    {"id", "at"} arrives or moves; {"id", "leave": true} leaves
    say       {"sentence", "emotion"?}                   -> {"speech_start_s", "errors"}
    rules     {}                                         -> loaded rules, errors, budget
    metrics   {}                                         -> {"content_type", "text"}: Prometheus text
    watch     {"topics"?, "rate_hz"?, "queue_len"?}      -> {"topics", "rate_hz", "queue_len",
              then one JSON line per message until the client closes (state_stream.py)
"""

from __future__ import annotations

import os

from .. import wire
from .control import StreamingReply, takes
from .state_stream import DEFAULT_QUEUE_LEN, DEFAULT_RATE_HZ


WATCH_ARGS = ("topics", "rate_hz", "queue_len")


def make_handlers(rt) -> dict:
    """{command: async handler(args) -> result} for `rt` (a Runtime)."""

    async def ping(args: dict) -> dict:
        return {"pid": os.getpid()}

    async def status(args: dict) -> dict:
        return rt.status()

    @takes("name", "params", "layer", "wait")
    async def gesture(args: dict) -> dict:
        name = wire.name_field(args, "name")
        params = wire.gesture_params(args.get("params"))
        layer = wire.name_field(args, "layer", required=False)
        wait = wire.flag_field(args, "wait", False)
        return await rt.gesture(name, params, layer, wait=wait)

    async def gestures(args: dict) -> dict:
        return rt.gestures()

    async def stop(args: dict) -> dict:
        rt.stop("stop command")
        return {"holding": True}

    async def resume(args: dict) -> dict:
        return {"resumed": rt.resume()}

    async def shutdown(args: dict) -> dict:
        rt.shutdown()
        return {"shutting_down": True}

    @takes("sentence", "speaker", "speaker_at", "wait")
    async def hear(args: dict) -> dict:
        sentence = wire.text_field(args, "sentence")
        at = args.get("speaker_at")
        if at is not None:
            at = wire.position_m(at, "speaker_at")
        speaker = wire.name_field(args, "speaker", default="speaker")
        wait = wire.flag_field(args, "wait", True)
        return await rt.hear(sentence, speaker=speaker, at=at, wait=wait)

    @takes("id", "at", "leave")
    async def person(args: dict) -> dict:
        pid = wire.name_field(args, "id")
        if wire.flag_field(args, "leave", False):
            await rt.leave(pid)
            return {"people": len(rt.people)}
        arrived = await rt.person_at(pid, wire.position_m(args.get("at"), "at"))
        return {"people": len(rt.people), "arrived": arrived}

    @takes("sentence", "emotion")
    async def say(args: dict) -> dict:
        sentence = wire.text_field(args, "sentence")
        emotion = wire.name_field(args, "emotion", default="NORMAL")
        return await rt.say(sentence, emotion)

    async def rules(args: dict) -> dict:
        return rt.rules_status()

    async def metrics(args: dict) -> dict:
        return {"content_type": rt.metrics.content_type(), "text": rt.metrics_text().decode()}

    @takes(*WATCH_ARGS)
    async def watch(args: dict) -> StreamingReply:
        return await watch_handler(rt.stream)(args)   # the stream looked up per request

    return {"ping": ping, "status": status, "gesture": gesture, "gestures": gestures,
            "stop": stop, "resume": resume, "shutdown": shutdown, "hear": hear, "person": person, "say": say,
            "rules": rules, "watch": watch, "metrics": metrics}


def watch_handler(stream):
    """The `watch` command over `stream` (a StateStream: the daemon's, or a replay's)."""

    @takes(*WATCH_ARGS)
    async def watch(args: dict) -> StreamingReply:
        sub = stream.subscribe(args.get("topics"), args.get("rate_hz", DEFAULT_RATE_HZ),
                               args.get("queue_len", DEFAULT_QUEUE_LEN))
        return StreamingReply({"topics": sorted(sub.topics), "rate_hz": sub.rate_hz, "queue_len": sub.queue_len},
                              sub, sub.wait_closed, sub.close)

    return watch
