"""The control socket's blocking client: one request, one reply (the protocol is in
daemon/control.py). Light on purpose: `rmdb stop` must work when nothing but the standard
library and this file can be imported, so it imports nothing of the daemon or numerics."""

from __future__ import annotations

import json
import socket
from pathlib import Path

from .errors import RmdbError

DEFAULT_SOCKET_PATH = "~/.cache/rmdb/control.sock"   # control.socket_path's default


class NoDaemonError(RmdbError):
    """Nobody is listening on the control socket."""


def connect(path: Path, timeout_s: float) -> socket.socket:
    """A socket connected to the daemon at `path`, `timeout_s` on every later operation.
    Raises NoDaemonError when nobody listens there, RmdbError (one clear line) when the
    daemon does not accept: backlog full (EAGAIN), no accept within `timeout_s`, other errors."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(timeout_s)
    try:
        s.connect(str(path))
    except OSError as exc:
        s.close()
        raise _connect_error(path, exc, timeout_s) from None
    return s


def _connect_error(path: Path, exc: OSError, timeout_s: float) -> RmdbError:
    if isinstance(exc, (FileNotFoundError, ConnectionRefusedError)):
        return NoDaemonError(f"no rmdb daemon is running at {path} ({exc.strerror}); "
                             f"start one with `rmdb run`")
    if isinstance(exc, BlockingIOError):  # EAGAIN: the listen backlog is full
        return RmdbError(f"{path}: the daemon is not accepting connections (busy or hung); "
                         f"try again, or restart it")
    if isinstance(exc, TimeoutError):
        return RmdbError(f"{path}: the daemon did not accept the connection within {timeout_s:g} s "
                         f"(busy or hung)")
    return RmdbError(f"{path}: cannot connect to the daemon: {exc.strerror or exc}")


def _request_line(cmd: str, args: dict) -> bytes:
    try:
        return json.dumps({"id": 1, "cmd": cmd, "args": args}, allow_nan=False).encode() + b"\n"
    except ValueError:
        raise RmdbError(f"{cmd}: arguments must be finite numbers (NaN and Infinity are not JSON)") from None


def _first_reply(s: socket.socket, f, path: Path, cmd: str, line: bytes, timeout_s: float) -> dict:
    """Sends `line` and reads the reply line, every failure one clear RmdbError."""
    try:
        s.sendall(line)
        raw = f.readline()
    except TimeoutError:
        raise RmdbError(f"{path}: the daemon did not answer '{cmd}' within {timeout_s:g} s "
                        f"(hung?); `rmdb status` shows whether it still ticks") from None
    except OSError as exc:
        raise RmdbError(f"{path}: the connection to the daemon failed: {exc.strerror or exc}") from None
    if not raw.endswith(b"\n"):
        raise RmdbError(f"{path}: the daemon closed the connection without replying")
    return _parse_line(path, raw)


def request(path: Path, cmd: str, args: dict | None = None, timeout_s: float = 10.0) -> dict:
    """Blocking client for the CLI: one request, one reply. Raises NoDaemonError when no
    daemon listens on `path`, RmdbError (one clear line) when one listens but fails: busy,
    hung (no reply within `timeout_s`), hung up, or a reply that is not JSON."""
    line = _request_line(cmd, args or {})
    s = connect(path, timeout_s)
    try:
        with s.makefile("rb") as f:
            return _first_reply(s, f, path, cmd, line, timeout_s)
    finally:
        s.close()


def watch(path: Path, topics: list[str] | None = None, rate_hz: float = 30.0, timeout_s: float = 10.0,
          silence_s: float | None = None):
    """Blocking client of the `watch` stream: yields the reply's result first, then every
    message (dicts) until the daemon closes the stream; closing the generator closes the
    connection. Connecting fails as `request` does. `silence_s`: RmdbError when no message
    came for that long (None: wait)."""
    args: dict = {"rate_hz": rate_hz}
    if topics:
        args["topics"] = list(topics)
    line = _request_line("watch", args)
    s = connect(path, timeout_s)
    try:
        with s.makefile("rb") as f:
            reply = _first_reply(s, f, path, "watch", line, timeout_s)
            if not reply.get("ok"):
                err = reply.get("error", {})
                raise RmdbError(f"daemon refused watch: {err.get('message')} ({err.get('code')})")
            yield reply["result"]
            s.settimeout(silence_s)
            while True:
                try:
                    raw = f.readline()
                except TimeoutError:
                    raise RmdbError(f"{path}: no stream message for {silence_s:g} s (daemon hung?)") from None
                except OSError as exc:
                    raise RmdbError(f"{path}: the stream failed: {exc.strerror or exc}") from None
                if not raw:
                    return
                yield _parse_line(path, raw)
    finally:
        s.close()


def _parse_line(path: Path, raw: bytes) -> dict:
    if not raw:
        raise RmdbError(f"{path}: the daemon closed the connection without replying")
    try:
        msg = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise RmdbError(f"{path}: the daemon sent a line that is not JSON") from None
    if not isinstance(msg, dict):
        raise RmdbError(f"{path}: the daemon sent a line that is not a JSON object")
    return msg
