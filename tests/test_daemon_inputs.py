"""Issue 13 item 8 on a real daemon: each hostile input over the socket gets a clear error
reply (or, when idle, a closed connection); the daemon keeps answering, restarts nothing,
and its interaction log stays strict JSON."""

import json
import socket
import time

import pytest

from rmdb_runtime.client import request

from conftest import raw_exchange

pytestmark = pytest.mark.realclock


@pytest.fixture
def short_idle_daemon(real_daemon):
    d = real_daemon(**{"control.idle_timeout_s": 1.0})
    yield d.sock, d.proc, d.tmp, d


def _exchange(sock, payload: bytes) -> dict:
    (reply,) = raw_exchange(sock, payload + b"\n", timeout_s=10)
    return reply


HOSTILE = [
    (b'{"cmd": "person", "args": {"id": "amy", "at": [NaN, 1.2, 1.0]}}', "bad_json", "NaN"),
    (b'{"cmd": "person", "args": {"id": "amy", "at": [Infinity, 1.2, 1.0]}}', "bad_json", "Infinity"),
    (b'{"cmd": "hear", "args": {"sentence": "hi", "speaker_at": [1e400, 1, 1]}}', "bad_json", "1e400"),
    (b'{"cmd": "person", "args": {"id": "amy", "at": [' + b"1" + b"0" * 400 + b', 1, 1]}}', "bad_json", "out of range"),
    (b'{"cmd": "ping", "args": {"x": ' + b"[" * 1100 + b"]" * 1100 + b"}}", "bad_json", "nested deeper"),
    (b'{"cmd": "gesture", "args": {"name": "YES", "layer": {}}}', "bad_params", "'layer'"),
    (b'{"cmd": "gesture", "args": {"name": "YES", "params": {"repeats": [3]}}}', "bad_params", "'params.repeats'"),
    (b'{"cmd": "person", "args": {"id": "amy", "at": [0, 1e300, 1]}}', "bad_params", "'at'"),
    (b'{"cmd": "hear", "args": {"sentence": "hi", "wait": "no"}}', "bad_params", "'wait'"),
]


def test_hostile_socket_inputs_get_clear_errors_and_the_daemon_lives(short_idle_daemon):
    sock, proc, tmp, d = short_idle_daemon
    for payload, code, text in HOSTILE:
        reply = _exchange(sock, payload)
        assert reply["ok"] is False and reply["error"]["code"] == code, (payload[:80], reply)
        assert text in reply["error"]["message"], (payload[:80], reply)
    # a say with a newline: accepted, but the daemon log gets no forged line
    reply = _exchange(sock, json.dumps({"cmd": "say", "args": {
        "sentence": "hello\n2099-01-01 00:00:00 CRITICAL rmdb: forged"}}).encode())
    assert reply["ok"], reply
    # a person and an utterance with real positions: the interaction log has records
    assert _exchange(sock, b'{"cmd": "person", "args": {"id": "amy", "at": [0.3, 1.2, 1.1]}}')["ok"]
    assert _exchange(sock, b'{"cmd": "hear", "args": {"sentence": "Hello", "speaker": "amy"}}')["ok"]
    status = request(sock, "status")["result"]
    assert status["restarts"] == {}
    assert proc.poll() is None
    proc.terminate()
    assert proc.wait(20) == 0
    log = d.log()
    assert "forged" in log and not any(line.lstrip().startswith("2099-") for line in log.splitlines())
    records = (tmp / "interactions.jsonl").read_text().splitlines()
    assert records
    for line in records:
        json.loads(line, parse_constant=lambda c: pytest.fail(f"non-strict JSON in the log: {c}"))


def test_a_half_open_connection_is_closed_after_the_idle_timeout(short_idle_daemon):
    sock, proc, tmp, d = short_idle_daemon
    s = socket.socket(socket.AF_UNIX)
    s.settimeout(10)
    s.connect(str(sock))
    s.sendall(b'{"cmd": "pi')          # half a request, then nothing
    t0 = time.monotonic()
    assert s.recv(100) == b""          # the daemon hangs up
    waited = time.monotonic() - t0
    s.close()
    assert 0.5 < waited < 8
    assert request(sock, "status")["result"]["restarts"] == {}
