"""The web operator console: an aiohttp server in the daemon's own event loop (config
`console.listen`, off by default).

Security rules:
- loopback only: a listen address that is not loopback is refused at start unless
  `console.allow_remote` is true;
- a random token (secrets, 256 bits) is made at every start and printed on stderr with the
  console's URL; every request must present it (compared in constant time, hmac): the
  `X-RMDB-Token` header, `Authorization: Bearer <token>` (what a Prometheus scrape config
  sends) or a `token` query parameter, or for page and static GETs only the
  SameSite=Strict, HttpOnly cookie the first authorised page load sets. Commands (POST) and
  the stream (WebSocket, whose Origin must also be this server) never accept the cookie, so
  another site's page cannot drive the robot through the operator's browser;
- commands go through the control socket's own path (ControlServer.handle_line: the same
  parser, handler table and validation), limited to CONSOLE_COMMANDS; `shutdown` and the
  socket's streaming commands are not among them. Nothing the socket refuses is reachable.

Sources: the server serves a `ConsoleSource` (robot, watch, command, metrics): `LiveSource`
wraps the daemon's Runtime; `ReplaySource` a StateStream fed by a recording (replay.py's
`replay_into`, `rmdb replay FILE --console HOST:PORT`), whose robot-driving commands are
refused with 409 `replay: no robot`. The token and loopback rules are the server's, the same
for both.

Routes: `/` the page, `/static/...` its files (three.js and urdf-loader vendored from npm by
tools/vendor-console-js), `/robot.urdf` the description (robot/urdf.py), `POST /api/command`
{"cmd", "args"} -> the control reply (a refusal with a 4xx, or 5xx for the daemon's own
failure: `ERROR_STATUS`), `/metrics` the Prometheus text (daemon/metrics.py), `/ws` the state stream (state_stream.py) as one JSON text
message per stream message: `joints` at `console.rate_hz`, the other sampled topics at
`console.status_rate_hz` (a page's panels need no more; a slow machine's browser is spared a
flood of DOM updates), events as they happen; a browser that falls `console.queue_len` messages
behind is dropped (closed with 1011), never waited for.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import logging
import os
import secrets
import socket
import sys
from pathlib import Path

from aiohttp import WSMsgType, web

from ..errors import ConfigError
from ..robot.urdf import urdf_text
from .. import wire
from ..wire import WireError, dumps_strict, parse_request_line
from .control import error_reply, request_envelope, request_id
from .state_stream import TOPICS

log = logging.getLogger("rmdb.console")

STATIC_DIR = Path(__file__).resolve().parent / "console_static"
TOKEN_BYTES = 32
TOKEN_HEADER = "X-RMDB-Token"
TOKEN_COOKIE = "rmdb_console"
# what an operator does from the console: a subset of the control socket's commands
CONSOLE_COMMANDS = frozenset({"ping", "status", "gestures", "gesture", "stop", "resume", "hear", "person",
                              "say", "rules"})
# the 3D view follows `joints` at console.rate_hz; the panels need the rest at status_rate_hz
FAST_TOPICS = ("joints",)
STATUS_TOPICS = tuple(t for t in TOPICS if t not in FAST_TOPICS)
WS_SLOW_CLOSE_CODE = 1011   # "internal error": the server gave up on a reader that fell behind
SHUTDOWN_TIMEOUT_S = 2.0    # at daemon shutdown, requests still running after this are cut


def parse_listen(listen: str, allow_remote: bool) -> tuple[str, int]:
    """'host:port' (IPv6 as [addr]:port) -> (host, port); ConfigError naming console.listen for
    a bad one, or for a non-loopback host without console.allow_remote."""
    where = "console.listen"
    host, sep, port_text = listen.rpartition(":")
    host = host.strip("[]")
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not sep or not host or not 0 <= port <= 65535:
        raise ConfigError(f"{where}: expected host:port (port 0..65535), got {listen!r}")
    if not allow_remote and not is_loopback(host):
        raise ConfigError(f"{where}: {host} is not a loopback address; the console listens on "
                          "loopback only unless console.allow_remote is true")
    return host, port


def is_loopback(host: str) -> bool:
    """True when every address `host` resolves to is a loopback one."""
    try:
        infos = socket.getaddrinfo(host, None, proto=socket.IPPROTO_TCP)
    except OSError:
        return False
    addresses = {ipaddress.ip_address(info[4][0].split("%")[0]) for info in infos}
    return bool(addresses) and all(a.is_loopback for a in addresses)


def token_matches(presented: str | None, token: str) -> bool:
    """Constant-time comparison (hmac.compare_digest) of a presented token with ours."""
    return presented is not None and hmac.compare_digest(presented.encode(), token.encode())


# the HTTP status of a control reply the socket refused, by its error code (control.py): the
# request's fault is a 4xx, the daemon's a 5xx; a code not listed is the request's fault
ERROR_STATUS = {"bad_json": 400, "bad_request": 400, "bad_params": 400, "unknown_command": 400,
                "too_long": 413, "driver_fault": 409, "busy": 503, "internal": 500}
BAD_REQUEST_STATUS = 400
NOT_ALLOWED_STATUS = 403   # a command the console does not offer (shutdown, watch)


def reply_status(reply: dict) -> int:
    """200 for a control reply that is ok, else the status its error code stands for (the
    body stays the socket's reply: code and message, which names e.g. the unknown gesture)."""
    if reply.get("ok"):
        return 200
    return ERROR_STATUS.get(reply.get("error", {}).get("code"), BAD_REQUEST_STATUS)


class LiveSource:
    """The console's source in the daemon: its Runtime's public API."""

    def __init__(self, rt):
        self.rt = rt
        self.robot = rt.robot
        self.max_request_bytes = rt.config.control.max_line_bytes

    def watch(self, topics, rate_hz: float, queue_len: int):
        return self.rt.watch(topics, rate_hz, queue_len)

    async def command(self, body: bytes, req: dict) -> tuple[int, dict]:
        reply = await self.rt.control.handle_line(body)
        return reply_status(reply), reply

    def metrics(self) -> tuple[int, bytes, str]:
        return 200, self.rt.metrics_text(), self.rt.metrics.content_type()


REPLAY_REFUSED_STATUS = 409   # Conflict: the request is fine, but a replay has no robot to drive
# what a replay answers itself; every other console command needs the robot
REPLAY_COMMANDS = frozenset({"ping", "status", "gestures"})


class ReplaySource:
    """The console's source for a recording: `stream` is the StateStream replay_into feeds;
    `robot` the description the page draws; `gestures` the library's listing (the page shows
    the same controls; using them is refused)."""

    def __init__(self, stream, robot, path, gestures: dict, max_request_bytes: int, progress=None):
        self.stream = stream
        self.robot = robot
        self.path = str(path)
        self.gestures = gestures
        self.max_request_bytes = max_request_bytes
        self.progress = progress or (lambda: {})   # the replay's state, for status

    def watch(self, topics, rate_hz: float, queue_len: int):
        return self.stream.subscribe(topics, rate_hz, queue_len)

    async def command(self, body: bytes, req: dict) -> tuple[int, dict]:
        rid, cmd, args = request_envelope(req)
        if cmd not in REPLAY_COMMANDS:
            return REPLAY_REFUSED_STATUS, {"id": rid, "ok": False, "error": {
                "code": "replay", "message": f"replay: no robot ({cmd} needs the live daemon; this console "
                                             f"plays {self.path})"}}
        try:
            wire.known_keys(args, (), cmd)   # what a replay answers takes no arguments
        except WireError as exc:
            return BAD_REQUEST_STATUS, error_reply(rid, exc.code, str(exc))
        if cmd == "gestures":
            result = self.gestures
        else:
            result = {"pid": os.getpid(), "replay": self.path, **self.progress()}
        return 200, {"id": rid, "ok": True, "result": result}

    def metrics(self) -> tuple[int, bytes, str]:
        return REPLAY_REFUSED_STATUS, b"replay: no robot, no metrics (a recording has none)\n", "text/plain"


class ConsoleServer:
    """The console's aiohttp application, serving a source (LiveSource or ReplaySource)."""

    def __init__(self, source, config, token: str | None = None):
        self.source = source
        self.config = config
        self.host, self.port = parse_listen(config.listen, config.allow_remote)
        self.token = token or secrets.token_urlsafe(TOKEN_BYTES)
        self.refused = 0          # requests without the right token
        self.clients = 0          # browsers on the stream now
        self.dropped = 0          # browsers dropped for falling behind
        self.joints_sent = 0      # joints messages handed to browsers' sockets
        self._urdf = urdf_text(source.robot)
        self._runner: web.AppRunner | None = None
        self._subscriptions: set = set()   # the browsers' stream subscriptions, ended at close
        self.url: str | None = None

    def app(self) -> web.Application:
        app = web.Application(middlewares=[self._auth], client_max_size=self.source.max_request_bytes)
        app.router.add_get("/", self._page)
        app.router.add_get("/robot.urdf", self._robot_urdf)
        app.router.add_post("/api/command", self._command)
        app.router.add_get("/ws", self._stream)
        app.router.add_get("/metrics", self._metrics)
        app.router.add_static("/static/", STATIC_DIR, follow_symlinks=False)
        return app

    async def start(self) -> None:
        self._runner = web.AppRunner(self.app(), access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port, shutdown_timeout=SHUTDOWN_TIMEOUT_S)
        await site.start()
        self.port = int(self._runner.addresses[0][1])   # the port chosen for port 0
        host = f"[{self.host}]" if ":" in self.host else self.host
        self.url = f"http://{host}:{self.port}/"
        # printed, not logged: the operator needs it whatever the log level
        print(f"rmdb console: {self.url}?token={self.token}", file=sys.stderr, flush=True)
        log.info("console listening on %s", self.url)

    async def close(self) -> None:
        for sub in list(self._subscriptions):
            sub.close()   # each stream handler then closes its WebSocket and returns
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    def status(self) -> dict:
        return {"url": self.url, "clients": self.clients, "dropped": self.dropped, "refused": self.refused,
                "joints_sent": self.joints_sent}

    # ---- authorisation -----------------------------------------------------------------------
    @web.middleware
    async def _auth(self, request: web.Request, handler):
        bearer = request.headers.get("Authorization", "")
        presented = (request.headers.get(TOKEN_HEADER) or request.query.get("token")
                     or (bearer[len("Bearer "):] if bearer.startswith("Bearer ") else None))
        cookie_ok = request.method == "GET" and request.path != "/ws"
        if not token_matches(presented, self.token) and not (
                cookie_ok and token_matches(request.cookies.get(TOKEN_COOKIE), self.token)):
            self.refused += 1
            return web.Response(status=401, text="rmdb console: a valid token is required "
                                                 "(the URL the daemon printed at start)\n")
        if request.path == "/ws" and not self._same_origin(request):
            self.refused += 1
            return web.Response(status=403, text="rmdb console: cross-origin stream refused\n")
        response = await handler(request)
        response.headers["Cache-Control"] = "no-store"
        response.headers["X-Content-Type-Options"] = "nosniff"
        return response

    @staticmethod
    def _same_origin(request: web.Request) -> bool:
        origin = request.headers.get("Origin")
        return origin is None or origin == f"{request.scheme}://{request.host}"

    # ---- routes ------------------------------------------------------------------------------
    async def _page(self, request: web.Request) -> web.StreamResponse:
        response = web.FileResponse(STATIC_DIR / "index.html")
        response.set_cookie(TOKEN_COOKIE, self.token, httponly=True, samesite="Strict", path="/")
        return response

    async def _robot_urdf(self, request: web.Request) -> web.Response:
        return web.Response(text=self._urdf, content_type="application/xml")

    async def _metrics(self, request: web.Request) -> web.Response:
        status, body, content_type = self.source.metrics()
        response = web.Response(body=body, status=status)
        response.headers["Content-Type"] = content_type
        return response

    async def _command(self, request: web.Request) -> web.Response:
        """One control request, through the control server's own path, if the console allows it."""
        try:
            body = await request.read()
        except web.HTTPRequestEntityTooLarge:   # the socket's reply to an over-long line, as JSON
            return _json(error_reply(None, "too_long", f"request body longer than "
                                f"{self.source.max_request_bytes} bytes"), ERROR_STATUS["too_long"])
        req = None
        try:
            req = parse_request_line(body)
            rid, cmd, _ = request_envelope(req)
        except WireError as exc:   # not JSON, or not a request: the socket's refusal, as a 400
            return _json(error_reply(request_id(req), exc.code, str(exc)), BAD_REQUEST_STATUS)
        if cmd not in CONSOLE_COMMANDS:
            return _json(error_reply(rid, "not_allowed", f"{cmd!r:.60} is not a console command; allowed: "
                                f"{', '.join(sorted(CONSOLE_COMMANDS))}"), NOT_ALLOWED_STATUS)
        status, reply = await self.source.command(body, req)
        return _json(reply, status)

    async def _stream(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=None, max_msg_size=self.source.max_request_bytes)
        await ws.prepare(request)
        subs = []
        try:
            for topics, rate_hz in ((FAST_TOPICS, self.config.rate_hz), (STATUS_TOPICS, self.config.status_rate_hz)):
                subs.append(self.source.watch(topics, rate_hz, self.config.queue_len))
        except WireError as exc:   # too many subscribers: this browser is refused
            for sub in subs:
                sub.close()
            await ws.close(code=WS_SLOW_CLOSE_CODE, message=str(exc)[:100].encode())
            return ws
        self.clients += 1
        self._subscriptions.update(subs)

        async def pump(sub) -> None:
            async for msg in sub:
                await ws.send_str(dumps_strict(msg))
                self.joints_sent += msg["topic"] == "joints"

        async def until_closed() -> None:
            async for msg in ws:   # the page sends nothing; this reads the close frame
                if msg.type == WSMsgType.ERROR:
                    return

        try:
            async with asyncio.TaskGroup() as tg:
                tasks = [tg.create_task(pump(sub)) for sub in subs] + [tg.create_task(until_closed())]
                await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
                for task in tasks:
                    task.cancel()
        except* (ConnectionError, RuntimeError):
            pass   # the browser went away mid-send
        finally:
            for sub in subs:
                sub.close()
                self._subscriptions.discard(sub)
            self.clients -= 1
        if any(sub.dropped_reason is not None for sub in subs):
            self.dropped += 1
            await ws.close(code=WS_SLOW_CLOSE_CODE, message=b"fell behind the stream")
        elif not ws.closed:
            await ws.close()
        return ws


def _json(obj, status: int) -> web.Response:
    return web.Response(text=dumps_strict(obj), status=status, content_type="application/json")
