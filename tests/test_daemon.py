"""The daemon as a user meets it: a real `rmdb run` process, the CLI, the control socket."""

import json
import os
import signal
import socket
import stat
import subprocess
import time

import numpy as np

from rmdb_runtime.client import request

from conftest import raw_exchange, rmdb, write_config


def test_cli_without_a_daemon_fails_with_a_clear_message(tmp_path):
    cfg = write_config(tmp_path)
    for args in (["status"], ["stop"], ["gesture", "YES"], ["gesture", "--list"]):
        r = rmdb("--config", str(cfg), *args)
        assert r.returncode == 3, (args, r.stderr)
        assert "no rmdb daemon is running at" in r.stderr and "rmdb run" in r.stderr


def test_gesture_status_and_stop_through_the_cli(daemon):
    cfg, proc, tmp = daemon
    c = ["--config", str(cfg)]
    r = rmdb(*c, "gesture", "--list")
    assert r.returncode == 0 and "BYEBYE" in r.stdout and "phi [-1, 1]" in r.stdout and "repeats [1, 6] = 3" in r.stdout
    r = rmdb(*c, "gesture", "SPREAD_BOTH", "--param", "amplitude=0.8")
    assert r.returncode == 0 and "SPREAD_BOTH on gesture" in r.stdout
    st = json.loads(rmdb(*c, "status", "--json").stdout)
    assert st["executor"]["layers"]["gesture"] == "SPREAD_BOTH"
    assert st["driver"]["backend"] == "mock" and st["driver"]["state"] == "ok"
    r = rmdb(*c, "gesture", "GAZE", "-p", "phi=2.5")
    assert r.returncode == 1 and "outside" in r.stderr
    r = rmdb(*c, "gesture", "YES", "--wait", "--param", "repeats=1")
    assert r.returncode == 0 and "-> completed" in r.stdout
    r = rmdb(*c, "stop")
    assert r.returncode == 0
    st = json.loads(rmdb(*c, "status", "--json").stdout)
    assert st["executor"]["holding"] and st["executor"]["hold_reason"] == "stop command"
    text = rmdb(*c, "status").stdout
    assert "HOLDING" in text and "ticks" in text
    assert proc.poll() is None


def test_garbage_on_the_control_socket_gets_error_replies_and_the_daemon_lives(daemon):
    cfg, proc, tmp = daemon
    sock = tmp / "control.sock"
    before = request(sock, "status")["result"]["executor"]["ticks"]
    cases = [
        (b"this is not json\n", "bad_json"),
        (b"\xff\xfe\x00\x01\n", "bad_json"),
        (b"[1, 2, 3]\n", "bad_request"),
        (b'{"cmd": 5}\n', "bad_request"),
        (b'{"cmd": "gesture", "args": [1]}\n', "bad_request"),
        (b'{"cmd": "dance"}\n', "unknown_command"),
        (b'{"cmd": "gesture", "args": {"name": 5}}\n', "bad_params"),
        (b'{"cmd": "gesture", "args": {"name": "YES", "params": {"repeats": "many"}}}\n', "bad_params"),
        (b'{"cmd": "gesture", "args": {"name": "YES", "params": "fast"}}\n', "bad_params"),
        (b'{"cmd": "gesture", "args": {"name": "NOPE"}}\n', "bad_params"),
    ]
    for payload, code in cases:
        (reply,) = raw_exchange(sock, payload, 1)
        assert reply["ok"] is False and reply["error"]["code"] == code, (payload, reply)
    # a 1 MB line: one too_long reply, then the same connection still works
    replies = raw_exchange(sock, b"x" * 1_000_000 + b"\n" + b'{"id": 9, "cmd": "ping"}\n', 2)
    assert replies[0]["error"]["code"] == "too_long"
    assert replies[1]["id"] == 9 and replies[1]["ok"]
    # several requests in one write, and a client that hangs up mid-line
    replies = raw_exchange(sock, b'{"id": 1, "cmd": "ping"}\n{"id": 2, "cmd": "ping"}\n', 2)
    assert [r["id"] for r in replies] == [1, 2]
    s = socket.socket(socket.AF_UNIX)
    s.connect(str(sock))
    s.sendall(b'{"cmd": "pi')
    s.close()
    time.sleep(0.2)
    after = request(sock, "status")["result"]
    assert after["executor"]["ticks"] > before  # still ticking all along
    assert after["control"]["errors"] >= len(cases)
    assert proc.poll() is None


def test_control_socket_is_private(daemon):
    cfg, proc, tmp = daemon
    mode = stat.S_IMODE(os.stat(tmp / "control.sock").st_mode)
    assert mode == 0o600


def test_a_second_daemon_on_the_same_socket_refuses_to_start(daemon):
    cfg, proc, tmp = daemon
    r = rmdb("--config", str(cfg), "run", timeout=60)
    assert r.returncode == 1 and "another daemon is already listening" in r.stderr
    assert request(tmp / "control.sock", "ping")["ok"]


def _wait_exit(proc, timeout=20):
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise


def test_sigterm_eases_to_neutral_closes_the_driver_and_exits_cleanly(daemon, robot):
    cfg, proc, tmp = daemon
    sock = tmp / "control.sock"
    request(sock, "gesture", {"name": "SPREAD_BOTH"})
    time.sleep(0.6)  # arms out wide when the signal comes
    proc.send_signal(signal.SIGTERM)
    assert _wait_exit(proc) == 0
    err = (tmp / "daemon.log").read_text()
    assert "received SIGTERM" in err and "easing to the neutral pose" in err
    assert not sock.exists()
    with np.load(tmp / "record.npz", allow_pickle=False) as rec:
        cmd = rec["commanded"]
    assert np.allclose(cmd[-1], robot.neutral, atol=1e-6)
    assert np.abs(cmd[-40:] - robot.neutral).max() > 0.05  # it really was moving back
    assert np.all(np.abs(np.diff(cmd, axis=0)) * 30 <= robot.velocity_limit + 1e-9)


def test_sigint_shuts_down_too(daemon, robot):
    cfg, proc, tmp = daemon
    proc.send_signal(signal.SIGINT)
    assert _wait_exit(proc) == 0
    assert "received SIGINT" in (tmp / "daemon.log").read_text()


def test_bad_config_is_reported_before_anything_starts(tmp_path):
    cfg = write_config(tmp_path, **{"executor.rate_hz": "fast"})
    r = rmdb("--config", str(cfg), "run")
    assert r.returncode == 1 and "key 'executor.rate_hz': expected a number" in r.stderr
