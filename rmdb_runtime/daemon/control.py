"""The local control socket: JSON lines over a Unix socket (mode 0600).

Request:  {"id": 7, "cmd": "gesture", "args": {"name": "YES", "params": {"repeats": 3}}}
Reply:    {"id": 7, "ok": true, "result": {...}}
          {"id": 7, "ok": false, "error": {"code": "bad_params", "message": "..."}}

Arguments may also sit beside "cmd" ({"cmd": "watch", "rate_hz": 30}); one given both there
and under "args" is refused, and so is an argument the command does not take (bad_params,
naming it and the ones it takes: handlers declare theirs with `takes`). A streaming command (`watch`) is answered once, then sends one
JSON line per message until the client closes or the stream drops it (a reader that does
not keep up); the connection takes no further requests meanwhile (input is ignored).

Error codes: bad_json, bad_request, unknown_command, bad_params, too_long, internal.
Whatever arrives, the connection gets an error reply and the daemon keeps running; a line
longer than max_line_bytes is answered with too_long and skipped up to its newline. Requests
are parsed strictly and replies written strictly (wire.py: finite numbers, bounded integers
and nesting). A connection that sends nothing (or will not read its replies) for
idle_timeout_s is closed: a half-open peer never holds a task and a buffer for good.
The blocking client the CLI uses is rmdb_runtime/client.py (light: no daemon imports).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import socket
from pathlib import Path
from dataclasses import dataclass
from typing import AsyncIterator, Awaitable, Callable

from ..errors import RmdbError
from .. import wire
from ..wire import WireError, dumps_strict, parse_request_line

log = logging.getLogger("rmdb.control")

Handler = Callable[[dict], Awaitable[object]]

# A request the daemon understood but refuses; `code` goes into the reply. One class with the
# wire checks, so a handler's field check and the parser's refusal reply alike.
RequestError = WireError

# the request's own keys; any other top-level key is an argument
ENVELOPE_KEYS = frozenset({"id", "cmd", "args"})


@dataclass
class StreamingReply:
    """What a streaming command's handler returns: `result` is the reply, then each message
    of `messages` is one JSON line; `wait_closed()` returns (the reason, None when closed
    normally) once the stream ended on its side; `close()` is called however it ends."""

    result: dict
    messages: AsyncIterator[dict]
    wait_closed: Callable[[], Awaitable[str | None]]
    close: Callable[[], None]


class ControlServer:
    def __init__(self, path: Path, handlers: dict[str, Handler], max_line_bytes: int = 65536,
                 idle_timeout_s: float = 60.0):
        self.path = Path(path)
        self.handlers = handlers
        self.max_line_bytes = max_line_bytes
        self.idle_timeout_s = idle_timeout_s
        self.idle_closed = 0
        self.server: asyncio.AbstractServer | None = None
        self.requests = 0
        self.errors = 0
        self.streams = 0            # watch connections open now
        self.streams_dropped = 0    # closed because their reader did not keep up
        self._connections: set[asyncio.Task] = set()
        self._owns_path = False  # only the daemon that bound the socket may remove it

    async def start(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        if self.path.exists() or self.path.is_symlink():
            if _is_live(self.path):
                raise RmdbError(f"{self.path}: another daemon is already listening here")
            self.path.unlink()  # stale socket from a daemon that died
        old = os.umask(0o177)  # the socket is born 0600: no window where others can connect
        try:
            self.server = await asyncio.start_unix_server(self._serve, path=str(self.path),
                                                          limit=self.max_line_bytes + 1)
        finally:
            os.umask(old)
        self._owns_path = True
        os.chmod(self.path, 0o600)

    async def close(self) -> None:
        if self.server is not None:
            self.server.close()
            for task in list(self._connections):
                task.cancel()
            with contextlib.suppress(Exception):
                await self.server.wait_closed()
            self.server = None
        if self._owns_path:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
            self._owns_path = False

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        self._connections.add(task)
        buf = bytearray()
        discarding = False
        try:
            while True:
                try:
                    chunk = await asyncio.wait_for(reader.read(65536), self.idle_timeout_s)
                except TimeoutError:
                    self.idle_closed += 1
                    log.info("control connection idle for %.0f s; closed", self.idle_timeout_s)
                    break
                if not chunk:
                    break
                buf += chunk
                while True:
                    nl = buf.find(b"\n")
                    if nl < 0:
                        if len(buf) > self.max_line_bytes:
                            if not discarding:
                                await self._reply(writer, error_reply(None, "too_long",
                                                  f"request line longer than {self.max_line_bytes} bytes"))
                                discarding = True
                            buf.clear()
                        break
                    line, buf = bytes(buf[:nl]), buf[nl + 1:]
                    if discarding:  # the tail of an over-long line
                        discarding = False
                        continue
                    if len(line) > self.max_line_bytes:
                        await self._reply(writer, error_reply(None, "too_long",
                                          f"request line longer than {self.max_line_bytes} bytes"))
                        continue
                    if line.strip():
                        reply, stream = await self.dispatch_line(line)
                        await self._reply(writer, reply)
                        if stream is not None:
                            await self._stream(reader, writer, stream)
                            return
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        except TimeoutError:  # a peer that does not read its replies
            self.idle_closed += 1
            log.info("control connection did not read its reply for %.0f s; closed", self.idle_timeout_s)
        finally:
            self._connections.discard(task)
            writer.close()
            with contextlib.suppress(Exception):
                await writer.wait_closed()

    async def _reply(self, writer: asyncio.StreamWriter, reply: dict) -> None:
        writer.write(dumps_strict(reply).encode() + b"\n")
        await asyncio.wait_for(writer.drain(), self.idle_timeout_s)

    async def _stream(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                      stream: StreamingReply) -> None:
        """Send the stream's messages until the client closes (EOF) or the stream ends (a
        dropped subscriber: its socket buffer is thrown away, the connection aborted)."""
        self.streams += 1

        take_ready = getattr(stream.messages, "take_ready", None)

        async def pump() -> None:
            async for msg in stream.messages:
                batch = [msg, *take_ready()] if take_ready is not None else [msg]
                writer.write(b"".join(dumps_strict(m).encode() + b"\n" for m in batch))   # one send
                await writer.drain()   # a reader that stalls here fills its queue and is dropped

        async def until_eof() -> None:
            while await reader.read(65536):
                pass   # a watch takes no requests

        dropped = None
        try:
            async with asyncio.TaskGroup() as tg:
                tasks = [tg.create_task(pump()), tg.create_task(until_eof()),
                         tg.create_task(stream.wait_closed())]
                done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
                if tasks[2] in done:
                    dropped = tasks[2].result()
                for task in tasks:
                    task.cancel()
        except* (ConnectionError, asyncio.IncompleteReadError):
            pass
        finally:
            stream.close()
            self.streams -= 1
        if dropped is not None:
            self.streams_dropped += 1
            writer.transport.abort()   # a reader that does not read would keep close() waiting

    async def handle_line(self, line: bytes) -> dict:
        """The reply to one request line (a streaming command's stream is closed at once:
        only a connection can carry one)."""
        reply, stream = await self.dispatch_line(line)
        if stream is not None:
            stream.close()
        return reply

    async def dispatch_line(self, line: bytes) -> tuple[dict, StreamingReply | None]:
        """The reply to one request line, and the stream a streaming command opened."""
        self.requests += 1
        try:
            req = parse_request_line(line)
        except WireError as exc:
            self.errors += 1
            return error_reply(None, exc.code, str(exc)), None
        try:
            rid, cmd, args = request_envelope(req)
        except RequestError as exc:
            self.errors += 1
            return error_reply(request_id(req), exc.code, str(exc)), None
        handler = self.handlers.get(cmd)
        if handler is None:
            self.errors += 1
            return error_reply(rid, "unknown_command",
                          f"unknown command {cmd!r}; known: {', '.join(sorted(self.handlers))}"), None
        try:
            wire.known_keys(args, getattr(handler, "arg_keys", ()), cmd)
            result = await handler(args)
        except RequestError as exc:
            self.errors += 1
            return error_reply(rid, exc.code, str(exc)), None
        except RmdbError as exc:
            self.errors += 1
            return error_reply(rid, "bad_params", str(exc)), None
        except Exception as exc:  # noqa: BLE001 - a bad request must never take the daemon down
            self.errors += 1
            log.exception("control command %s failed", cmd)
            return error_reply(rid, "internal", f"{type(exc).__name__}: {exc}"), None
        if isinstance(result, StreamingReply):
            return {"id": rid, "ok": True, "result": result.result}, result
        return {"id": rid, "ok": True, "result": result}, None


def takes(*keys: str):
    """Declare the arguments a handler reads: dispatch refuses any other key (bad_params,
    naming it); a handler without the declaration takes none."""
    def mark(handler):
        handler.arg_keys = frozenset(keys)
        return handler
    return mark


def request_id(req) -> int | str | None:
    """The request's id when it is one a reply may echo (an int or a string), else None."""
    rid = req.get("id") if isinstance(req, dict) else None
    return rid if isinstance(rid, (int, str)) and not isinstance(rid, bool) else None


def request_envelope(req) -> tuple[int | str | None, str, dict]:
    """A parsed request -> (id, cmd, args), the arguments beside "cmd" merged into "args";
    RequestError (bad_request) for a request that is not an object, a cmd that is not a
    string, args that are not an object, or an argument given in both places. The socket and
    the console both take this path."""
    if not isinstance(req, dict):
        raise RequestError("bad_request", f"a request must be a JSON object, got {type(req).__name__}")
    cmd, args = req.get("cmd"), req.get("args", {})
    if not isinstance(cmd, str):
        raise RequestError("bad_request", "'cmd' must be a string")
    if not isinstance(args, dict):
        raise RequestError("bad_request", "'args' must be an object")
    beside = {k: v for k, v in req.items() if k not in ENVELOPE_KEYS}
    twice = sorted(set(beside) & set(args))
    if twice:
        raise RequestError("bad_request", f"{twice[0]!r} given both beside 'cmd' and in 'args'")
    return request_id(req), cmd, {**args, **beside}


def error_reply(rid, code: str, message: str) -> dict:
    return {"id": rid, "ok": False, "error": {"code": code, "message": message}}


def _is_live(path: Path) -> bool:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.settimeout(0.5)
        s.connect(str(path))
        return True
    except OSError:
        return False
    finally:
        s.close()
