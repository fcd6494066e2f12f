"""The command line's seams: what a client command imports, where it finds the socket,
and which spellings of its arguments it accepts."""

import json
import socket
import subprocess
import sys
import threading

import pytest

from rmdb_runtime.cli import main
from rmdb_runtime.cli.status_text import status_lines

from conftest import REPO, recv_lines, write_config

HEAVY = ("numpy", "scipy", "numba", "rmdb_runtime.motion.planning", "rmdb_runtime.daemon.planners")


class FakeDaemon:
    """A control socket that records each request and answers from `results` by command."""

    def __init__(self, path, results):
        self.path, self.results, self.requests = path, results, []
        self.srv = socket.socket(socket.AF_UNIX)
        self.srv.bind(str(path))
        self.srv.listen(4)
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.srv.accept()
            except OSError:
                return
            with conn:
                req = json.loads(recv_lines(conn))
                self.requests.append(req)
                conn.sendall(json.dumps({"id": req["id"], "ok": True,
                                         "result": self.results.get(req["cmd"], {})}).encode() + b"\n")

    def close(self):
        self.srv.close()


@pytest.fixture
def fake_daemon(tmp_path):
    d = FakeDaemon(tmp_path / "fake.sock", {
        "stop": {"holding": True},
        "person": {"id": "bob"},
        "hear": {"rule": "r.R", "score": 1, "sentence": "ok", "emotion": "NORMAL", "interrupted": False},
    })
    yield d
    d.close()


def test_rmdb_stop_imports_no_numerics_and_no_planner(tmp_path):
    code = ("import sys\nfrom rmdb_runtime.cli import main\n"
            f"rc = main(['--socket', {str(tmp_path / 'none.sock')!r}, 'stop'])\n"
            f"heavy = sorted(m for m in sys.modules if m.startswith({HEAVY!r}))\n"
            "print(rc, heavy)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.stdout.strip() == "3 []", (r.stdout, r.stderr)
    assert "no rmdb daemon is running at" in r.stderr


def test_socket_and_config_are_accepted_after_the_subcommand(fake_daemon, tmp_path, capsys):
    assert main(["stop", "--socket", str(fake_daemon.path)]) == 0
    cfg = write_config(tmp_path, **{"control.socket_path": str(fake_daemon.path)})
    assert main(["stop", "--config", str(cfg)]) == 0
    assert main(["--config", str(cfg), "stop"]) == 0
    assert [r["cmd"] for r in fake_daemon.requests] == ["stop"] * 3
    assert capsys.readouterr().out.count("holding") == 3


def test_a_relative_socket_path_is_relative_to_the_config_file(fake_daemon, tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("control:\n  socket_path: fake.sock\n")
    assert main(["--config", str(cfg), "stop"]) == 0


def test_rmdb_config_env_names_the_config_of_every_command(fake_daemon, tmp_path, monkeypatch, capsys):
    cfg = write_config(tmp_path, **{"control.socket_path": str(fake_daemon.path)})
    monkeypatch.setenv("RMDB_CONFIG", str(cfg))
    assert main(["stop"]) == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("executor: {rate_hz: -1}\n")
    monkeypatch.setenv("RMDB_CONFIG", str(bad))
    assert main(["robot", "info"]) == 1          # a full-config command reads it too, and refuses it
    assert "rate_hz" in capsys.readouterr().err


def test_negative_coordinates_are_positions_not_options(fake_daemon, capsys):
    s = ["--socket", str(fake_daemon.path)]
    assert main(["hear", "Where is the bathroom?", "--speaker-at", "-0.5,1.2,1.6", *s]) == 0
    assert main(["person", "at", "bob", "-0.6,1.2,1.5", *s]) == 0
    hear, person = fake_daemon.requests
    assert hear["args"]["speaker_at"] == [-0.5, 1.2, 1.6]
    assert person["args"] == {"id": "bob", "at": [-0.6, 1.2, 1.5]}


def test_a_broken_config_does_not_break_stop(fake_daemon, tmp_path, capsys):
    broken = tmp_path / "broken.yaml"
    broken.write_text("control: [\nexecutor: {rate_hz: nope}\n")
    assert main(["--config", str(broken), "stop", "--socket", str(fake_daemon.path)]) == 0
    assert "warning" not in capsys.readouterr().err       # --socket: the config is never read
    half = tmp_path / "half.yaml"                          # valid YAML, invalid config: the key is enough
    half.write_text(f"control:\n  socket_path: {fake_daemon.path}\nexecutor: {{rate_hz: nope}}\n")
    assert main(["--config", str(half), "stop"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_an_unreadable_config_falls_back_to_the_default_socket_with_a_warning(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HOME", str(tmp_path))
    broken = tmp_path / "broken.yaml"
    broken.write_text("control: [\n")
    assert main(["--config", str(broken), "stop"]) == 3
    err = capsys.readouterr().err
    assert "warning" in err and "broken.yaml:" in err
    assert f"no rmdb daemon is running at {tmp_path}/.cache/rmdb/control.sock" in err
    assert err.count("\n") == 2


def test_usage_errors_exit_2_with_one_line(capsys):
    assert main(["gesture"]) == 2
    assert capsys.readouterr().err.strip() == "rmdb gesture: give a gesture NAME or --list"
    with pytest.raises(SystemExit) as exc:
        main(["person", "at"])
    assert exc.value.code == 2


def test_names_the_cli_keeps_without_importing_them_match_their_source():
    from rmdb_runtime.cli import db, experiments, socket_path
    from rmdb_runtime.config import DEFAULT_CONFIG
    from rmdb_runtime.experiments.demo import SYSTEMS
    from rmdb_runtime.motion.classify.retrieval import METHODS

    assert socket_path.SHIPPED_CONFIG == DEFAULT_CONFIG
    assert db.QUERY_METHODS == METHODS
    assert experiments.SYSTEM_NAMES == list(SYSTEMS)


def test_the_default_socket_is_the_configs_default(tmp_path):
    from rmdb_runtime.cli.socket_path import socket_path_from_config
    from rmdb_runtime.config import load_config

    cfg = tmp_path / "c.yaml"
    cfg.write_text("logging: {level: INFO}\n")
    assert socket_path_from_config(cfg) == load_config(cfg).control.socket_path


STATUS = {
    "pid": 7, "uptime_s": 12.0, "rss_mb": 80.0, "clock": "real",
    "driver": {"backend": "serial", "state": "ok", "frames_written": 10, "frames_dropped": 0, "errors": 0,
               "last_error": None},
    "executor": {"layers": {"gesture": "YES", "gaze": None}, "holding": False, "hold_reason": None,
                 "ticks": 360, "rate_hz": 30.0, "missed": 0, "lateness_ms": {"p50": 0.1, "p99": 0.4},
                 "compute_ms": {"p99": 0.2}, "clamped_ticks": 0,
                 "stall_guard": {"stalls": 2, "longest_stall_s": 0.31, "stalled_now": False}},
    "rules": {"loaded": 37, "errors": 0, "interactions": 4, "rule_errors": 0, "overruns": 3,
              "disabled": {"slow.Slow": "over budget 3 times"}},
    "events": {"waiting": 0, "refused": 1},
    "watchdog": {"systemd": False, "tick_stalls": 0},
    "interaction_log": {"path": "/tmp/i.jsonl", "written": 4, "pending": 0, "failed_writes": 0, "dropped": 0,
                        "last_error": None},
}


def test_status_shows_stall_guard_rules_overruns_disabled_events_and_the_log():
    text = "\n".join(status_lines(STATUS))
    assert "stall guard: 2 stalls, longest 0.31 s" in text
    assert "3 overruns" in text and "rule disabled: slow.Slow: over budget 3 times" in text
    assert "events: 0 waiting, 1 refused" in text and "watchdog: systemd off" in text
    assert "interaction log /tmp/i.jsonl: 4 written" in text
    assert "measured" not in text                 # a daemon without it: nothing guessed


def test_status_shows_the_measured_state_next_to_the_commanded_one():
    st = json.loads(json.dumps(STATUS))
    st["driver"]["measured"] = {"age_s": 0.05, "positions": [0.1, -0.2, 0.3]}
    lines = status_lines(st)
    motion = next(i for i, line in enumerate(lines) if line.startswith("motion:"))
    assert lines[motion + 1] == "measured: age_s 0.05, positions [0.1, -0.2, 0.3]"
    st["driver"]["measured"] = None
    assert "measured: - (the driver reads nothing back)" in status_lines(st)


def test_status_prints_the_commanded_state_beside_the_measured_one_per_part():
    st = json.loads(json.dumps(STATUS))
    st["executor"]["commanded"] = {"neck": [0.0, 0.1], "hand_l": [0.3]}
    st["driver"]["measured"] = {"neck": [0.0, 0.09], "hand_l": [0.29]}
    lines = status_lines(st)
    i = next(i for i, line in enumerate(lines) if line.startswith("commanded:"))
    assert lines[i] == "commanded: neck [0, 0.1], hand_l [0.3]"
    assert lines[i + 1] == "measured: neck [0, 0.09], hand_l [0.29]"
