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
from rmdb_runtime.daemon.app import GIL_SWITCH_INTERVAL_S

from conftest import REPO

HOG_S = 4.0                 # each CPU hog ends by itself after this long
may_be_realtime = pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO needs root or CAP_SYS_NICE here")


def _policy(tid: int) -> str:
    out = subprocess.run(["chrt", "-p", str(tid)], capture_output=True, text=True, check=True).stdout
    return out.splitlines()[0].rsplit(":", 1)[1].strip()


@may_be_realtime
def test_enter_makes_this_thread_fifo_its_threads_helpers_below_it_children_normal_and_leave_restores():
    import threading

    release = threading.Event()
    before = threading.Thread(target=release.wait, name="alive-at-enter")
    before.start()
    sched = realtime.enter(50)
    try:
        assert (sched.policy, sched.priority, sched.error) == ("SCHED_FIFO", 50, None)
        seen = []
        t = threading.Thread(target=lambda: seen.append(realtime.current_policy()), name="started-after")
        t.start()
        t.join()
        assert seen == [("SCHED_FIFO", realtime.HELPER_PRIORITY)]        # a helper, below the loop
        assert "alive-at-enter" in sched.helpers.values()                 # adopted at enter
        assert _policy(before.native_id) == "SCHED_FIFO|SCHED_RESET_ON_FORK"
        child = subprocess.run(["chrt", "-p", "0"], capture_output=True, text=True).stdout   # pid 0: itself
        assert "SCHED_OTHER" in child                                     # reset on fork: processes
        assert sched.status()["helper_priority"] == realtime.HELPER_PRIORITY
    finally:
        sched.leave()
        release.set()
        before.join()
    assert realtime.current_policy() == ("SCHED_OTHER", 0)
    assert sched.helpers == {}
    seen = []
    t = threading.Thread(target=lambda: seen.append(realtime.current_policy()))
    t.start()
    t.join()
    assert seen == [("SCHED_OTHER", 0)]                                   # the start hook is gone


TICK_S = 1 / 30             # the executor's default tick period
INVERSION_RUN_S = 5.0
HOG_START_S = 0.5        # the hogs' interpreters start before the loop is measured
# medians measured at load ~5.8 with the helper SCHED_FIFO 1: 0.35-0.40 ms (the switch interval
# and a wake-up); SCHED_OTHER (before): 0.78-1.44 ms, up to 2.9 ms at load 7.5
INVERSION_MEDIAN_MS = 0.6
# worst wake: after 0.6-7 ms in most runs, one 52 ms (the machine); before 8-84 ms here, 97-360 ms
# in a 30 Hz loop with 3 hogs at load 5-8
INVERSION_MAX_MS = 100.0


@pytest.mark.realclock
@may_be_realtime
def test_a_busy_helper_thread_cannot_hold_the_gil_against_the_realtime_loop_while_other_sessions_hog_the_cpus():
    """GIL priority inversion: a SCHED_OTHER thread holding the GIL, preempted by the machine's
    load, keeps the SCHED_FIFO loop waiting. CPU hogs in sessions of their own (autogroup: each
    session gets a fair share whatever its nice), one pure-Python helper thread flat out; the
    loop wakes at 30 Hz: it gets the GIL back within about one switch interval at the median
    and is never late by INVERSION_MAX_MS."""
    import threading

    stop = threading.Event()

    def busy():
        while not stop.is_set():
            pass

    hog = "import time\nend = time.monotonic() + %r\nwhile time.monotonic() < end: pass\n" % (HOG_START_S + INVERSION_RUN_S + 1)
    hogs = [subprocess.Popen([sys.executable, "-c", hog], start_new_session=True)
            for _ in range((os.cpu_count() or 2) + 1)]
    time.sleep(HOG_START_S)
    interval_s = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)   # as the daemon runs
    sched = realtime.enter(50)
    helper = threading.Thread(target=busy, name="busy-helper")
    late_ms = []
    try:
        helper.start()
        next_s = time.monotonic() + TICK_S
        end_s = time.monotonic() + INVERSION_RUN_S
        while time.monotonic() < end_s:
            time.sleep(max(0.0, next_s - time.monotonic()))
            late_ms.append((time.monotonic() - next_s) * 1e3)
            next_s += TICK_S
    finally:
        sched.leave()
        sys.setswitchinterval(interval_s)
        stop.set()
        helper.join()
        for h in hogs:
            h.wait(timeout=INVERSION_RUN_S + 30)
    assert len(late_ms) > 0.9 * INVERSION_RUN_S / TICK_S
    late_ms.sort()
    assert late_ms[len(late_ms) // 2] < INVERSION_MEDIAN_MS, late_ms[::10]
    assert late_ms[-1] < INVERSION_MAX_MS, late_ms[-5:]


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
    # its Python threads (stall guard, planner plumbing, rule workers) below it, so no GIL holder
    # is preempted by the machine's load; threads of C libraries (no GIL) stay as they are
    helpers = {int(tid): name for tid, name in st["scheduling"]["helpers"].items()}
    assert {"rmdb-stall-guard", "QueueFeederThread"} <= set(helpers.values())
    alive = {int(t) for t in os.listdir(f"/proc/{d.proc.pid}/task")}
    assert all(_policy(t) == "SCHED_FIFO|SCHED_RESET_ON_FORK" for t in helpers if t in alive)
    assert st["scheduling"]["helper_priority"] == realtime.HELPER_PRIORITY
    children = open(f"/proc/{d.proc.pid}/task/{d.proc.pid}/children").read().split()
    assert children and all(_policy(int(c)) == "SCHED_OTHER" for c in children)   # the planner process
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
