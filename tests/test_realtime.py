"""executor.realtime_priority: the event loop at SCHED_FIFO (reset on fork), a warning and the
normal scheduler where not permitted, and a real daemon that keeps its deadlines at it while
both cores are busy."""

import json
import os
import shutil
import subprocess
import sys
import time

import pytest

from rmdb_runtime.cli.status_text import status_lines
from rmdb_runtime.daemon import realtime

from conftest import REPO

HOG_S = 4.0                 # each CPU hog ends by itself after this long
may_be_realtime = pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root or CAP_SYS_NICE here")


def _policy(tid: int) -> str:
    out = subprocess.run(["chrt", "-p", str(tid)], capture_output=True, text=True, check=True).stdout
    return out.splitlines()[0].rsplit(":", 1)[1].strip()


@may_be_realtime
def test_enter_makes_this_thread_fifo_its_new_threads_and_children_normal_and_leave_restores():
    import threading

    sched = realtime.enter(50)
    try:
        assert (sched.policy, sched.priority, sched.error) == ("SCHED_FIFO", 50, None)
        seen = []
        t = threading.Thread(target=lambda: seen.append(realtime.current_policy()))
        t.start()
        t.join()
        assert seen == [("SCHED_OTHER", 0)]                       # reset on fork: threads too
        child = subprocess.run(["chrt", "-p", "0"], capture_output=True, text=True).stdout   # pid 0: itself
        assert "SCHED_OTHER" in child
    finally:
        sched.leave()
    assert realtime.current_policy() == ("SCHED_OTHER", 0)


def test_a_refused_priority_is_a_warning_and_the_normal_scheduler_not_an_error(tmp_path):
    code = ("import json, logging; logging.basicConfig(); from rmdb_runtime.daemon import realtime; "
            "s = realtime.enter(50); print(json.dumps(s.status()))")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    # root without CAP_SYS_NICE (and no rtprio limit) is refused, as a lab's unprivileged user is
    without = ["setpriv", "--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice"] if os.geteuid() == 0 else []
    if without and not shutil.which("setpriv"):
        pytest.skip("setpriv (util-linux) is needed to run as root without CAP_SYS_NICE")
    r = subprocess.run([*without, sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       cwd=tmp_path, timeout=60)
    assert r.returncode == 0, r.stderr
    st = json.loads(r.stdout)
    assert st["policy"] == "SCHED_OTHER" and st["priority"] == 0 and st["requested_priority"] == 50
    assert "refused" in st["error"] and "realtime_priority: 0" in st["error"]
    assert "WARNING" in r.stderr and "executor.realtime_priority" in r.stderr
    line = next(x for x in status_lines(_status_with(st)) if x.startswith("scheduling:"))
    assert line.startswith("scheduling: SCHED_OTHER (NOT real-time: SCHED_FIFO 50 refused")


def _status_with(scheduling: dict) -> dict:
    return {"pid": 1, "uptime_s": 1.0, "rss_mb": 1.0, "clock": "real", "scheduling": scheduling,
            "driver": {"backend": "mock", "state": "ok", "frames_written": 0, "frames_dropped": 0, "errors": 0,
                       "last_error": None},
            "executor": {"layers": {}, "holding": False, "hold_reason": None, "ticks": 0, "rate_hz": 30.0,
                         "missed": 0, "lateness_ms": {"p50": 0.0, "p99": 0.0}, "compute_ms": {"p99": 0.0},
                         "clamped_ticks": 0}}


@pytest.mark.realclock
@may_be_realtime
def test_a_realtime_daemon_reports_fifo_and_keeps_its_deadlines_while_both_cores_are_hogged(real_daemon):
    d = real_daemon(**{"executor.realtime_priority": 50})
    st = d.status()
    assert st["scheduling"]["policy"] == "SCHED_FIFO" and st["scheduling"]["priority"] == 50
    assert st["scheduling"]["throttling"]["max_share"] < 1.0     # the kernel's RT throttling guards a bug
    assert _policy(d.proc.pid) == "SCHED_FIFO|SCHED_RESET_ON_FORK"   # the loop's thread (the main one)
    others = [int(t) for t in os.listdir(f"/proc/{d.proc.pid}/task") if int(t) != d.proc.pid]
    assert others and all(_policy(t) == "SCHED_OTHER" for t in others)   # synthesis, planner plumbing
    text = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "--socket", str(d.sock), "status"],
                          capture_output=True, text=True, cwd=REPO, timeout=30).stdout
    assert "scheduling: SCHED_FIFO priority 50" in text
    assert d.request("gesture", {"name": "SPREAD_BOTH"})["ok"]
    before = d.status()["executor"]
    hog = "import time\nend = time.monotonic() + %r\nwhile time.monotonic() < end: pass\n" % HOG_S
    hogs = [subprocess.Popen([sys.executable, "-c", hog]) for _ in range(os.cpu_count() or 2)]
    try:
        time.sleep(HOG_S - 0.5)
        during = d.status()["executor"]
    finally:
        for h in hogs:
            h.wait(timeout=HOG_S + 30)
    ticks = during["ticks"] - before["ticks"]
    assert ticks >= 0.95 * (HOG_S - 0.5) * before["rate_hz"], (ticks, before, during)
    assert during["missed"] - before["missed"] <= 3, (before["missed"], during["missed"])   # normal: ~10
    assert d.terminate() == 0
