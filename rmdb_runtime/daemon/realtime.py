"""Real-time scheduling of the daemon's event loop (config `executor.realtime_priority`).

As ros2_control's controller_manager runs its control loop: SCHED_FIFO at a fixed priority
(its default is 50) when the process may, a warning and the normal scheduler when it may not.
The thread that calls `enter` (the event loop's, which ticks) becomes real-time at `priority`,
with SCHED_RESET_ON_FORK: every process it starts (the planner and recogniser processes, espeak,
a browser the operator starts from a shell of the daemon) starts under SCHED_OTHER, so no other
work of the daemon outranks the rest of the machine.

The daemon's other threads (worker threads, the speech threads, the rules' workers, the
planner pool's plumbing) become SCHED_FIFO HELPER_PRIORITY (1), below the loop: they share the
loop's GIL, and a SCHED_OTHER thread that holds the GIL when the machine's load preempts it
makes the loop wait until the kernel runs it again (priority inversion through the GIL;
measured: 115-360 ms tick delays with one busy SCHED_OTHER helper and three CPU hogs in other
sessions, 24-32 ms with the helper at SCHED_FIFO 1; nice -20 does not help, since autogroup
shares CPU between sessions whatever a thread's nice). Threads alive at `enter` are set then;
threads started later set themselves on their first Python call (threading.setprofile).

Safety: a real-time thread that busy-loops starves everything of lower priority on its core.
Three things bound that here: (1) the daemon's Python threads share one GIL, so together they
run Python on at most one core (a helper's C code that releases the GIL, e.g. numpy or a file
read, is short: heavy work is in the planner and recogniser processes); (2) the kernel's RT
throttling (sched_rt_runtime_us / sched_rt_period_us, 950000 / 1000000 by default) leaves
every other task at least 5 % of each period even then; (3) the loop stays cooperative (every
step of the daemon is bounded: rule budgets, synthesis and planning off the loop), as without
it. `throttling()` reports the kernel's setting; status shows it.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
from dataclasses import dataclass, field

log = logging.getLogger("rmdb.realtime")

HELPER_PRIORITY = 1   # the daemon's other threads: above every SCHED_OTHER task, below the loop

RT_RUNTIME_PATH = "/proc/sys/kernel/sched_rt_runtime_us"
RT_PERIOD_PATH = "/proc/sys/kernel/sched_rt_period_us"
POLICY_NAMES = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR",
                getattr(os, "SCHED_BATCH", -1): "SCHED_BATCH", getattr(os, "SCHED_IDLE", -2): "SCHED_IDLE"}


def current_policy() -> tuple[str, int]:
    """(policy name, priority) of the calling thread (the reset-on-fork flag masked off)."""
    policy = os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK
    return POLICY_NAMES.get(policy, str(policy)), os.sched_getparam(0).sched_priority


def throttling() -> dict | None:
    """The kernel's RT throttling: runtime/period in microseconds and the share of a core a
    real-time task may hold (runtime -1: unlimited, share 1.0); None where /proc lacks it."""
    try:
        with open(RT_RUNTIME_PATH) as fh:
            runtime_us = int(fh.read())
        with open(RT_PERIOD_PATH) as fh:
            period_us = int(fh.read())
    except (OSError, ValueError):
        return None
    share = 1.0 if runtime_us < 0 else runtime_us / period_us
    return {"rt_runtime_us": runtime_us, "rt_period_us": period_us, "max_share": round(share, 4)}


@dataclass
class Scheduling:
    """What the daemon asked for and what it got (status `scheduling`)."""

    requested_priority: int            # executor.realtime_priority (0: not asked)
    policy: str = "SCHED_OTHER"
    priority: int = 0
    error: str | None = None           # why real-time was refused, when it was
    helpers: dict[int, str] = field(default_factory=dict)   # native thread id -> name, at HELPER_PRIORITY
    _saved: tuple | None = None        # the thread's policy before `enter`, for `leave`

    def status(self) -> dict:
        return {"requested_priority": self.requested_priority, "policy": self.policy,
                "priority": self.priority, "error": self.error, "throttling": throttling(),
                "helper_priority": HELPER_PRIORITY if self.helpers else None,
                "helpers": {str(tid): name for tid, name in sorted(self.helpers.items())}}

    def adopt(self, thread: threading.Thread) -> None:
        """`thread` (alive) at SCHED_FIFO HELPER_PRIORITY, reset on fork; a refusal is logged."""
        tid = thread.native_id
        if tid is None or tid in self.helpers:
            return
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(HELPER_PRIORITY))
        except OSError as exc:   # the thread ended meanwhile, or no right to
            log.debug("helper thread %s stays SCHED_OTHER: %s", thread.name, exc)
            return
        self.helpers[tid] = thread.name

    def _adopt_on_start(self, frame, event, arg) -> None:
        """threading.setprofile hook: a new thread's first Python call adopts it, then the
        hook removes itself from that thread (no cost after)."""
        sys.setprofile(None)
        self.adopt(threading.current_thread())

    def leave(self) -> None:
        """Back to the policy the thread had before `enter` (a Runtime run inside a test or a
        bench process must not leave that process real-time)."""
        if self._saved is None:
            return
        threading.setprofile(None)
        for tid in list(self.helpers):
            try:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
            except OSError:   # ended meanwhile
                pass
        self.helpers.clear()
        policy, param = self._saved
        try:
            os.sched_setscheduler(0, policy, param)
        except OSError as exc:
            log.warning("could not restore the scheduling policy after real-time: %s", exc)
        self._saved = None
        self.policy, self.priority = current_policy()


def enter(priority: int) -> Scheduling:
    """The calling thread at SCHED_FIFO `priority` (1..99) with SCHED_RESET_ON_FORK; 0 leaves
    it as it is. Never raises for a refusal: it is logged as a warning and reported."""
    sched = Scheduling(priority)
    if priority > 0:
        saved = (os.sched_getscheduler(0), os.sched_getparam(0))
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
            sched._saved = saved
        except OSError as exc:
            sched.error = (f"SCHED_FIFO {priority} refused ({exc.strerror or exc}): running under the normal "
                           "scheduler; grant it with CAP_SYS_NICE or an rtprio limit (limits.conf, "
                           "systemd LimitRTPRIO=), or set executor.realtime_priority: 0")
            log.warning("executor.realtime_priority: %s", sched.error)
    sched.policy, sched.priority = current_policy()
    if sched._saved is not None:
        main = threading.current_thread()
        for thread in threading.enumerate():
            if thread is not main:
                sched.adopt(thread)
        threading.setprofile(sched._adopt_on_start)
        log.info("event loop at %s priority %d, its threads at SCHED_FIFO %d (child processes: "
                 "SCHED_OTHER); RT throttling %s", sched.policy, sched.priority, HELPER_PRIORITY, throttling())
    return sched
