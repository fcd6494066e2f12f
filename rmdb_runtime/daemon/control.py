"""The local control socket: JSON lines over a Unix socket (mode 0600).

Request:  {"id": 7, "cmd": "gesture", "args": {"name": "YES", "params": {"repeats": 3}}}
Reply:    {"id": 7, "ok": true, "result": {...}}
          {"id": 7, "ok": false, "error": {"code": "bad_params", "message": "..."}}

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
from typing import Awaitable, Callable

from ..errors import RmdbError
from ..wire import WireError, dumps_strict, parse_request_line

log = logging.getLogger("rmdb.control")

Handler = Callable[[dict], Awaitable[object]]

# A request the daemon understood but refuses; `code` goes into the reply. One class with the
# wire checks, so a handler's field check and the parser's refusal reply alike.
RequestError = WireError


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
                                await self._reply(writer, _error(None, "too_long",
                                                  f"request line longer than {self.max_line_bytes} bytes"))
                                discarding = True
                            buf.clear()
                        break
                    line, buf = bytes(buf[:nl]), buf[nl + 1:]
                    if discarding:  # the tail of an over-long line
                        discarding = False
                        continue
                    if len(line) > self.max_line_bytes:
                        await self._reply(writer, _error(None, "too_long",
                                          f"request line longer than {self.max_line_bytes} bytes"))
                        continue
                    if line.strip():
                        await self._reply(writer, await self.handle_line(line))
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

    async def handle_line(self, line: bytes) -> dict:
        self.requests += 1
        try:
            req = parse_request_line(line)
        except WireError as exc:
            self.errors += 1
            return _error(None, exc.code, str(exc))
        if not isinstance(req, dict):
            self.errors += 1
            return _error(None, "bad_request", "a request must be a JSON object")
        rid = req.get("id")
        if rid is not None and not isinstance(rid, (int, str)):
            rid = None
        cmd, args = req.get("cmd"), req.get("args", {})
        if not isinstance(cmd, str):
            self.errors += 1
            return _error(rid, "bad_request", "'cmd' must be a string")
        if not isinstance(args, dict):
            self.errors += 1
            return _error(rid, "bad_request", "'args' must be an object")
        handler = self.handlers.get(cmd)
        if handler is None:
            self.errors += 1
            return _error(rid, "unknown_command",
                          f"unknown command {cmd!r}; known: {', '.join(sorted(self.handlers))}")
        try:
            result = await handler(args)
        except RequestError as exc:
            self.errors += 1
            return _error(rid, exc.code, str(exc))
        except RmdbError as exc:
            self.errors += 1
            return _error(rid, "bad_params", str(exc))
        except Exception as exc:  # noqa: BLE001 - a bad request must never take the daemon down
            self.errors += 1
            log.exception("control command %s failed", cmd)
            return _error(rid, "internal", f"{type(exc).__name__}: {exc}")
        return {"id": rid, "ok": True, "result": result}


def _error(rid, code: str, message: str) -> dict:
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
