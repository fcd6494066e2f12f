"""The control socket's wire: strict JSON in and out, every request field checked to the leaf."""

import asyncio
import json
import math
import re
import socket
import threading
import time

import pytest

from rmdb_runtime import wire
from rmdb_runtime.client import NoDaemonError, request, watch
from rmdb_runtime.daemon.control import ControlServer
from rmdb_runtime.errors import RmdbError
from rmdb_runtime.wire import WireError, dumps_strict, parse_request_line

from conftest import rmdb, write_config


@pytest.mark.parametrize("line, message", [
    (b'{"cmd": "person", "args": {"id": "a", "at": [NaN, 1, 1]}}', "NaN is not allowed"),
    (b'{"cmd": "person", "args": {"id": "a", "at": [Infinity, 1, 1]}}', "Infinity is not allowed"),
    (b'{"cmd": "person", "args": {"id": "a", "at": [-Infinity, 1, 1]}}', "-Infinity is not allowed"),
    (b'{"cmd": "person", "args": {"id": "a", "at": [1e400, 1, 1]}}', "number 1e400 is out of range"),
    (b'{"x": ' + b"1" * 401 + b"}", "integer of 401 digits is out of range"),
    (b'{"x": 9007199254740993}', "out of range"),
    (b"[" * 1100 + b"]" * 1100, "nested deeper than 32 levels"),
    (b'{"a": ' * 1100 + b"1" + b"}" * 1100, "nested deeper than 32 levels"),
    (b"\xff\xfe", "not UTF-8"),
    (b"{nope", "not a JSON line"),
    (b'{"cmd": "ping", "cmd": "stop"}', "key 'cmd' appears twice"),
    (b'{"cmd": "gesture", "args": {"name": "YES", "name": "BOW"}}', "key 'name' appears twice"),
])
def test_non_strict_json_is_refused_as_bad_json(line, message):
    with pytest.raises(WireError, match=message) as exc:
        parse_request_line(line)
    assert exc.value.code == "bad_json"


def test_brackets_inside_strings_do_not_count_as_nesting():
    doc = parse_request_line(json.dumps({"cmd": "say", "args": {"sentence": "[[[[" * 100 + '\\"{'}}).encode())
    assert doc["args"]["sentence"].startswith("[[[[")
    assert wire.nesting_depth(b'{"a": [1, {"b": []}]}') == 4


def test_replies_are_strict_json_even_when_a_result_holds_nan():
    text = dumps_strict({"ok": True, "result": {"p99_ms": float("nan"), "xs": [1.0, float("inf")]}})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {
        "ok": True, "result": {"p99_ms": None, "xs": [1.0, None]}}


@pytest.mark.parametrize("call, message", [
    (lambda: wire.position_m([0.0, math.nan, 1.0], "at"), r"'at' must be \[x, y, z\] in metres \(finite"),
    (lambda: wire.position_m([0, 1], "at"), r"'at' must be \[x, y, z\]"),
    (lambda: wire.position_m([0, True, 1], "at"), r"'at' must be \[x, y, z\]"),
    (lambda: wire.position_m([0, 1e9, 1], "at"), r"'at' must be within 100 m"),
    (lambda: wire.name_field({"layer": {}}, "layer", required=False), r"'layer' must be a non-empty printable string"),
    (lambda: wire.name_field({"id": "a\nb"}, "id"), r"'id' must be a non-empty printable string"),
    (lambda: wire.name_field({"id": "x" * 65}, "id"), r"'id' is 65 characters, over the 64"),
    (lambda: wire.text_field({"sentence": "x" * 3000}, "sentence"), r"'sentence' is 3000 characters"),
    (lambda: wire.text_field({"sentence": " "}, "sentence"), r"'sentence' must be a non-empty string"),
    (lambda: wire.flag_field({"wait": "no"}, "wait", True), r"'wait' must be true or false"),
    (lambda: wire.gesture_params({"phi": [1]}), r"'params.phi' must be a finite number"),
    (lambda: wire.gesture_params({"phi": "0.3"}), r"'params.phi' must be a finite number"),
    (lambda: wire.gesture_params({f"p{i}": 0 for i in range(17)}), r"'params' has 17 entries"),
    (lambda: wire.gesture_params("fast"), r"'params' must be an object"),
])
def test_request_fields_are_checked_to_the_leaf_naming_the_key(call, message):
    with pytest.raises(WireError, match=message) as exc:
        call()
    assert exc.value.code == "bad_params"


def test_absent_optional_fields_take_their_defaults():
    assert wire.name_field({}, "layer", required=False) is None
    assert wire.name_field({"speaker": None}, "speaker", default="speaker") == "speaker"
    assert wire.flag_field({}, "wait", True) is True and wire.gesture_params(None) == {}
    assert wire.position_m([0, 1.2, 1], "at") == (0.0, 1.2, 1.0)


def test_an_idle_half_open_connection_is_closed_after_the_timeout(tmp_path):
    async def main():
        async def ping(args):
            return {}

        server = ControlServer(tmp_path / "c.sock", {"ping": ping}, idle_timeout_s=0.3)
        await server.start()
        reader, writer = await asyncio.open_unix_connection(str(tmp_path / "c.sock"))
        writer.write(b'{"cmd": "pi')        # half a line, then silence
        await writer.drain()
        t0 = time.monotonic()
        eof = await asyncio.wait_for(reader.read(), 5)
        waited = time.monotonic() - t0
        writer.close()
        await server.close()
        return eof, waited, server.idle_closed

    eof, waited, closed = asyncio.run(main())
    assert eof == b"" and 0.2 < waited < 3 and closed == 1


def _silent_server(path):
    """A socket that accepts and never answers (a hung daemon)."""
    srv = socket.socket(socket.AF_UNIX)
    srv.bind(str(path))
    srv.listen(1)
    conns = []
    threading.Thread(target=lambda: conns.append(srv.accept()), daemon=True).start()
    return srv, conns   # the accepted socket stays open (referenced) until the test ends


def test_request_to_a_hung_daemon_raises_a_clear_error(tmp_path):
    srv, _conns = _silent_server(tmp_path / "hung.sock")
    with pytest.raises(RmdbError, match=r"did not answer 'status' within 0.3 s \(hung\?\)"):
        request(tmp_path / "hung.sock", "status", timeout_s=0.3)
    srv.close()


def test_cli_against_a_hung_daemon_prints_one_line_and_exits_1(tmp_path):
    cfg = write_config(tmp_path)
    srv, _conns = _silent_server(tmp_path / "control.sock")
    r = rmdb("--config", str(cfg), "--timeout", "0.5", "status")
    srv.close()
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip().count("\n") == 0 and "did not answer 'status'" in r.stderr
    assert "Traceback" not in r.stderr


def _bound_not_listening(path):
    """A socket file with nobody listening on it (a daemon that died without cleaning up)."""
    srv = socket.socket(socket.AF_UNIX)
    srv.bind(str(path))
    return srv, []


def _full_backlog(path):
    """A daemon that never accepts: its listen backlog fills and connect gets EAGAIN."""
    srv = socket.socket(socket.AF_UNIX)
    srv.bind(str(path))
    srv.listen(0)
    queued = []
    for _ in range(8):   # Linux queues backlog + 1 connections on a unix socket
        c = socket.socket(socket.AF_UNIX)
        c.settimeout(0.2)
        try:
            c.connect(str(path))
        except BlockingIOError:
            c.close()
            return srv, queued
        queued.append(c)
    raise AssertionError("the listen backlog never filled")


def _first_error(call):
    try:
        call()
    except RmdbError as exc:
        return exc
    raise AssertionError("no error raised")


@pytest.mark.parametrize("server, error, message", [
    (None, NoDaemonError, r"no rmdb daemon is running at .*\(No such file or directory\); start one"),
    (_bound_not_listening, NoDaemonError, r"no rmdb daemon is running at .*\(Connection refused\)"),
    (_full_backlog, RmdbError, r"the daemon is not accepting connections \(busy or hung\)"),
    (_silent_server, RmdbError, r"did not answer '(status|watch)' within 0.3 s \(hung\?\)"),
])
def test_watch_fails_to_connect_with_the_same_clear_error_as_request(tmp_path, server, error, message):
    path = tmp_path / "control.sock"
    srv, _keep = server(path) if server else (None, [])
    try:
        by_request = _first_error(lambda: request(path, "status", timeout_s=0.3))
        by_watch = _first_error(lambda: next(watch(path, timeout_s=0.3)))
    finally:
        if srv is not None:
            srv.close()
    for exc in (by_request, by_watch):
        assert type(exc) is error and re.search(message, str(exc)), exc
    assert str(by_watch) == str(by_request).replace("'status'", "'watch'")


def test_request_refuses_nan_arguments_before_sending(tmp_path):
    with pytest.raises(RmdbError, match="finite numbers"):
        request(tmp_path / "x.sock", "person", {"id": "a", "at": [math.nan, 0, 0]})


def test_the_depth_check_is_linear_on_escape_heavy_lines():
    t0 = time.perf_counter()
    for line in (b'"' + b'\\"' * 32000, b"[" * 65000, b'"' * 65000):
        with pytest.raises(WireError):
            parse_request_line(line)
    assert time.perf_counter() - t0 < 1.0
