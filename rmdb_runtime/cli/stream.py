"""`rmdb watch`: the running daemon's live state stream as JSON lines (daemon/state_stream.py);
`rmdb record`: the same into an MCAP file; `rmdb replay`: a recording printed at its pace, or
served to watchers on a socket; `rmdb metrics`: the Prometheus text (daemon/metrics.py).
Light like every client command: the socket client, the standard library and mcap."""

from __future__ import annotations

import json
import math
import sys
import time

from ..client import request, watch
from ..errors import RmdbError
from .options import UsageError, require_positive
from .socket_path import resolve_socket_path

STREAM_TOPICS = ("joints", "gestures", "people", "speech", "ticks", "driver", "utterance", "rule",
                 "interaction")   # state_stream.TOPICS (not imported: that pulls numpy in)
MIN_RATE_HZ = 0.1   # state_stream.MIN_RATE_HZ (a test keeps them equal); the daemon checks the top


def topics_option(text: str | None) -> list[str] | None:
    """'joints,ticks' -> ['joints', 'ticks'] (None: every topic); an unknown name is refused
    with the daemon's message (state_stream.check_topics), a recording's replay included."""
    if not text:
        return None
    topics = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in topics if t not in STREAM_TOPICS]
    if unknown:
        raise UsageError(f"'topics': unknown topic {unknown[0]!r:.80}; topics are {', '.join(STREAM_TOPICS)}")
    return topics


def check_stream_options(args) -> None:
    """--rate-hz finite and at least the stream's least (nan cannot even be sent as JSON) and
    --count at least 1 (0 would stream forever), refused before connecting."""
    if not math.isfinite(args.rate_hz) or args.rate_hz < MIN_RATE_HZ:
        raise UsageError(f"'rate_hz' must be a number in [{MIN_RATE_HZ:g}, the executor's rate], "
                         f"got {args.rate_hz!r:.40}")
    if args.count is not None and args.count < 1:
        raise UsageError(f"--count must be >= 1, got {args.count}")


ENDED_BY_DAEMON = ("the daemon ended the stream (it shut down, or dropped this client for not "
                   "reading fast enough)")


def stream_messages(args, ended: list | None = None):
    """The watch reply's result, then the daemon's messages, ended by --count/--seconds;
    `ended` gets ENDED_BY_DAEMON appended when the daemon closed the stream first."""
    check_stream_options(args)
    gen = watch(resolve_socket_path(args), topics_option(args.topics), args.rate_hz,
                timeout_s=getattr(args, "timeout", None) or 10.0)
    try:
        yield next(gen)
        end_s = time.monotonic() + args.seconds if args.seconds else None
        for n, msg in enumerate(gen, start=1):
            yield msg
            if (args.count and n >= args.count) or (end_s is not None and time.monotonic() >= end_s):
                return
        if ended is not None:
            ended.append(ENDED_BY_DAEMON)
    finally:
        gen.close()


def cmd_watch(args) -> int:
    ended: list = []
    messages = stream_messages(args, ended)
    header = next(messages)
    print(f"watching {', '.join(header['topics'])} at {header['rate_hz']:g} Hz", file=sys.stderr)
    try:
        for msg in messages:
            print(json.dumps(msg, separators=(",", ":")), flush=True)
    except BrokenPipeError:   # `rmdb watch | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        pass
    return _ended(ended)


def _ended(ended: list) -> int:
    """1 with the reason when the daemon ended the stream, else 0."""
    if ended:
        print(f"rmdb: {ended[0]}", file=sys.stderr)
        return 1
    return 0


def cmd_record(args) -> int:
    """The stream into an MCAP file until Ctrl-C, SIGTERM, --count or --seconds; a crash or
    a kill -9 loses at most the last chunk (session_file.py)."""
    import signal

    from ..daemon.session_file import SessionWriter

    require_positive(args.chunk_s, "--chunk-s")

    ended: list = []
    messages = stream_messages(args, ended)
    header = next(messages)
    writer = SessionWriter(args.out, args.chunk_s)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    print(f"recording {', '.join(header['topics'])} at {header['rate_hz']:g} Hz to {writer.path}",
          file=sys.stderr)
    try:
        for msg in messages:
            writer.write(msg)
    except KeyboardInterrupt:
        pass
    finally:
        messages.close()
        writer.close()
        signal.signal(signal.SIGTERM, previous)
    print(f"wrote {writer.messages} messages to {writer.path}", file=sys.stderr)
    return _ended(ended)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def cmd_replay(args) -> int:
    """Print a recording's messages at their recorded pace (--speed), or serve them (--serve)."""
    require_positive(args.speed, "--speed", zero=True)
    topics = topics_option(args.topics)
    if args.recover:
        from ..daemon.session_file import recover_session

        result = recover_session(args.file, args.recover)
        cut = f" (cut by a crash: {result['truncated']})" if result["truncated"] else ""
        print(f"recovered {result['messages']} messages on {result['channels']} channels from "
              f"{args.file}{cut} into {args.recover}", file=sys.stderr)
        return 0
    if args.serve and args.console:
        raise UsageError("--serve and --console are exclusive (one replay, one audience)")
    if args.console:
        return _replay_console(args, topics)
    if args.serve:
        import asyncio

        from ..daemon.replay import serve_replay

        print(f"serving {args.file} on {args.serve}; it starts when the first watcher connects",
              file=sys.stderr)
        result = asyncio.run(serve_replay(args.file, args.serve, args.speed, topics, args.wait_s))
        print(json.dumps(result), file=sys.stderr)
        return 0
    from ..daemon.session_file import ReadReport, read_session

    report = ReadReport()
    first_t = start = None
    try:
        for rec in read_session(args.file, topics, report):
            t_s = rec.message["t_s"]
            if args.speed > 0 and isinstance(t_s, (int, float)):
                if first_t is None:
                    first_t, start = t_s, time.monotonic()
                delay_s = start + (t_s - first_t) / args.speed - time.monotonic()
                if delay_s > 0:
                    time.sleep(delay_s)
            print(json.dumps(rec.message, separators=(",", ":")), flush=True)
    except BrokenPipeError:
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        return 130
    if report.truncated:
        print(f"{args.file}: the recording ends early (cut by a crash?): {report.truncated}", file=sys.stderr)
    print(f"{report.messages} messages", file=sys.stderr)
    return 0


def _replay_console(args, topics) -> int:
    """The web console served from a recording: the configured robot and gesture library (a
    recording carries neither), console.allow_remote/rate_hz/... from the config."""
    import asyncio
    from dataclasses import replace

    from ..daemon.replay import console_replay
    from ..daemon.session_file import read_session
    from ..motiondb.library import library_from_config
    from ..robot import load_description
    from .options import load_config

    next(read_session(args.file, topics), None)   # a missing or bad file fails now, not at the first browser
    cfg = load_config(args)
    robot = load_description(cfg.robot_description)
    library = library_from_config(cfg, robot)
    gestures = {"gestures": [library.info(n) for n in library.names()], "rejected": library.rejected}
    console = replace(cfg.console, listen=args.console)
    print(f"replaying {args.file} into the console; it starts when the first browser connects",
          file=sys.stderr, flush=True)
    result = asyncio.run(console_replay(args.file, console, robot, gestures, cfg.control.max_line_bytes,
                                        args.speed, topics, args.wait_s))
    print(json.dumps(result), file=sys.stderr)
    return 0


def cmd_metrics(args) -> int:
    """The daemon's metrics in the Prometheus text format (what the console's /metrics serves)."""
    reply = request(resolve_socket_path(args), "metrics", timeout_s=getattr(args, "timeout", None) or 10.0)
    if not reply.get("ok"):
        err = reply.get("error", {})
        raise RmdbError(f"daemon refused metrics: {err.get('message')} ({err.get('code')})")
    sys.stdout.write(reply["result"]["text"])
    return 0


def add_stream_options(p) -> None:
    p.add_argument("--topics", metavar="A,B", help=f"comma-separated, of: {', '.join(STREAM_TOPICS)} "
                                                   "(default: all)")
    p.add_argument("--rate-hz", type=float, default=30.0, help="sampled topics' rate (default 30)")
    p.add_argument("--count", type=int, help="stop after this many messages")
    p.add_argument("--seconds", type=float, help="stop after this long")


def register(sub, common) -> None:
    w = sub.add_parser("watch", help="print the daemon's live state stream (JSON lines)", parents=[common])
    add_stream_options(w)
    w.set_defaults(func=cmd_watch)
    r = sub.add_parser("record", help="record the daemon's state stream into an MCAP file", parents=[common])
    r.add_argument("--out", required=True, help="the .mcap file (never overwritten)")
    r.add_argument("--chunk-s", type=float, default=1.0,
                   help="chunks are fsynced this often: a crash loses at most this much (default 1)")
    add_stream_options(r)
    r.set_defaults(func=cmd_record)
    p = sub.add_parser("replay", help="print (or serve) a recorded session at its pace", parents=[common])
    p.add_argument("file", help="an MCAP session (rmdb record, recording.path)")
    p.add_argument("--speed", type=float, default=1.0, help="pace factor; 0: as fast as possible")
    p.add_argument("--topics", metavar="A,B", help="only these topics")
    p.add_argument("--serve", metavar="SOCKET", help="serve it to `rmdb watch --socket SOCKET` (and the "
                                                     "console) instead of printing")
    p.add_argument("--recover", metavar="OUT", help="rewrite a recording cut by a crash into a complete MCAP "
                                                    "file OUT (whole chunks, with a summary) instead of printing")
    p.add_argument("--console", metavar="HOST:PORT", help="serve it in the web operator console (the "
                   "configured robot; controls refused: 409 replay: no robot) instead of printing")
    p.add_argument("--wait-s", type=float, default=60.0,
                   help="with --serve/--console: how long to wait for a watcher/browser")
    p.set_defaults(func=cmd_replay)
    m = sub.add_parser("metrics", help="the daemon's metrics, Prometheus text format", parents=[common])
    m.set_defaults(func=cmd_metrics)
