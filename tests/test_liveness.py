"""Liveness on the real clock: a real daemon, driven through its socket, never freezes.

Each test is a trigger that froze the daemon for good on main before (100 % CPU, no ticks,
no socket, SIGTERM ignored): idle_s shorter than a gesture, the thesis' un-interruptible
exchange of two utterances, and thousands of queued utterances. The probe (`alive`) asks
for status and checks the executor ticks at about its rate; SIGTERM must still end it.
"""

import json
import socket
import time

import pytest

pytestmark = pytest.mark.realclock


def _hear(d, sentence, wait=True, timeout_s=20.0):
    reply = d.request("hear", {"sentence": sentence, "wait": wait}, timeout_s=timeout_s)
    assert reply["ok"], reply
    return reply["result"]


def test_idle_timer_shorter_than_a_gesture_never_freezes_the_daemon(real_daemon):
    d = real_daemon(**{"rules.idle_s": 3.0})
    _hear(d, "Where is the bathroom?")          # a pointing gesture longer than idle_s
    for _ in range(4):                           # past idle_s while the performer is busy
        d.alive(window_s=1.0)
    assert d.terminate() == 0


def test_two_utterances_on_an_uninterruptible_robot_never_freeze_the_daemon(real_daemon):
    d = real_daemon(**{"executor.interruptible": False})
    _hear(d, "Good morning", wait=False)
    time.sleep(1.0)
    _hear(d, "Where is the bathroom?", wait=False)
    for _ in range(4):
        d.alive(window_s=1.0)
    assert d.terminate() == 0


def test_three_thousand_queued_utterances_never_freeze_the_daemon(real_daemon):
    d = real_daemon()
    lines = b"".join(json.dumps({"id": i, "cmd": "hear",
                                 "args": {"sentence": "Where is the bathroom?" if i % 2 else "Hello",
                                          "wait": False}}).encode() + b"\n" for i in range(3000))
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(30)
    s.connect(str(d.sock))
    s.sendall(lines)
    buf = b""
    while buf.count(b"\n") < 3000:
        chunk = s.recv(1 << 16)
        assert chunk, "the daemon closed the connection"
        buf += chunk
    s.close()
    replies = [json.loads(x) for x in buf.splitlines()]
    assert len(replies) == 3000
    # every request is answered: queued, or refused with a clear error when the queue is full
    assert all(r["ok"] or r["error"]["code"] == "busy" for r in replies), \
        [r for r in replies if not r["ok"]][:3]
    for _ in range(5):
        st = d.alive(window_s=1.0)
    assert st["restarts"] == {}
    assert d.terminate() == 0


def test_systemd_gets_ready_then_watchdog_pings_while_ticking_then_stopping(tmp_path, real_daemon, monkeypatch):
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    path = tmp_path / "notify.sock"
    notify.bind(str(path))
    notify.settimeout(10)
    monkeypatch.setenv("NOTIFY_SOCKET", str(path))
    monkeypatch.setenv("WATCHDOG_USEC", "1000000")       # WatchdogSec=1: a ping every <= 0.5 s
    d = real_daemon()
    got = []
    t0 = time.monotonic()
    while got.count("WATCHDOG=1") < 3:
        got.append(notify.recv(256).decode())
    assert got[0] == "READY=1"
    assert (time.monotonic() - t0) < 3.0                  # three pings well within 3 s
    assert d.terminate() == 0
    rest = []
    notify.settimeout(0.5)
    try:
        while True:
            rest.append(notify.recv(256).decode())
    except socket.timeout:
        pass
    assert "STOPPING=1" in rest
