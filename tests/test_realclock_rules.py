"""A real `rmdb run` on the real clock with rules that sleep or loop, driven through its socket:
the daemon keeps answering, the executor keeps ticking, `rmdb stop` and SIGTERM still work."""

import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

from rmdb_runtime.client import request

from conftest import REPO, rmdb, write_config

pytestmark = pytest.mark.realclock

BAD_RULE = (
    "import time\n"
    "from rmdb_runtime.rules import Interaction, Rule, gesture\n"
    "class Bad(Rule):\n"
    "    def precondition(self, ctx):\n"
    "        {body}\n"
    "        return 100\n"
    "    def interaction(self, ctx):\n"
    "        return Interaction([gesture('YES')], 'the bad rule won')\n")
NEW_RULE = (
    "from rmdb_runtime.rules import Interaction, Rule, gesture\n"
    "class Pineapple(Rule):\n"
    "    def precondition(self, ctx):\n"
    "        return ctx.score_any(['pineapple']) * 1000\n"
    "    def interaction(self, ctx):\n"
    "        return Interaction([gesture('YES')], 'I like pineapple.')\n")


def _start(tmp_path, bad_body: str):
    rules = tmp_path / "rules"
    shutil.copytree(REPO / "rules", rules)
    (rules / "zz_bad.py").write_text(BAD_RULE.format(body=bad_body))
    cfg = write_config(tmp_path, **{"rules.directory": str(rules)})
    err = open(tmp_path / "daemon.log", "w")  # a file, not a pipe nobody drains
    proc = subprocess.Popen([sys.executable, "-m", "rmdb_runtime.cli", "--config", str(cfg), "run"],
                            cwd=REPO, stderr=err, text=True)
    sock = tmp_path / "control.sock"
    for _ in range(1200):
        if proc.poll() is not None:
            raise RuntimeError(f"daemon exited early: {(tmp_path / 'daemon.log').read_text()}")
        if sock.exists():
            try:
                request(sock, "ping", timeout_s=1)
                return cfg, proc, sock, rules
            except Exception:  # noqa: BLE001 - not ready yet
                pass
        time.sleep(0.05)
    proc.kill()
    raise RuntimeError("daemon did not come up")


def _status_answers_while(sock, busy: threading.Thread, max_reply_s: float = 1.0) -> int:
    """Ask `status` every 50 ms while `busy` runs; every reply within max_reply_s."""
    n = 0
    while busy.is_alive() or n < 5:
        t0 = time.monotonic()
        request(sock, "status", timeout_s=max_reply_s)
        assert time.monotonic() - t0 < max_reply_s
        n += 1
        time.sleep(0.05)
    return n


@pytest.mark.parametrize("body, hangs_import", [
    ("time.sleep(5)", "time.sleep(60)"),
    ("while True: pass", "while True: pass"),
], ids=["sleep", "while_true"])
def test_a_daemon_with_a_stalling_rule_keeps_answering_and_stops_on_sigterm(tmp_path, body, hangs_import):
    cfg, proc, sock, rules = _start(tmp_path, body)
    try:
        before = request(sock, "status")["result"]
        records = []
        for sentence in ["what is your name", "how old are you", "hello", "goodbye"]:
            t = threading.Thread(target=lambda s=sentence: records.append(
                request(sock, "hear", {"sentence": s, "speaker_at": [0.3, 1.2, 1.5]}, timeout_s=60)))
            t.start()
            assert _status_answers_while(sock, t) >= 5
            t.join()
        assert all(r["ok"] for r in records), records
        assert all(r["result"]["rule"] != "zz_bad.Bad" for r in records)
        after = request(sock, "status")["result"]
        assert after["rules"]["interactions"] == 4 + 1   # the answers, and the speaker's greeting
        assert after["rules"]["overruns"] >= 1
        assert "zz_bad.Bad" in after["rules"]["disabled"]
        missed = after["executor"]["missed"] - before["executor"]["missed"]
        assert missed <= 5, f"{missed} ticks missed while the rule stalled"

        # an import-time hang: that file's error; a later new file still loads
        (rules / "zz_hang.py").write_text(f"import time\n{hangs_import}\n")
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            errs = request(sock, "rules")["result"]["errors"]
            if str(rules / "zz_hang.py") in errs:
                break
            time.sleep(0.1)
        assert "zz_hang.py:2: import did not finish" in errs[str(rules / "zz_hang.py")]
        (rules / "zz_new.py").write_text(NEW_RULE)
        deadline = time.monotonic() + 5
        while "Pineapple" not in request(sock, "rules")["result"]["rules"]:
            assert time.monotonic() < deadline, "a new file did not load after an import hang"
            time.sleep(0.1)
        rec = request(sock, "hear", {"sentence": "pineapple"}, timeout_s=60)["result"]
        assert rec["rule"] == "zz_new.Pineapple"

        r = rmdb("--config", str(cfg), "stop")
        assert r.returncode == 0 and "holding" in r.stdout, r.stderr

        # SIGTERM while a reload is stuck in an import: the process still ends, cleanly
        (rules / "zz_hang2.py").write_text(f"import time\n{hangs_import}\n")
        time.sleep(0.6)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
        assert time.monotonic() - t0 < 5
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
