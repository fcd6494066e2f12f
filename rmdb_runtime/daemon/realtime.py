"""Real-time scheduling of the daemon's event loop (config `executor.realtime_priority`).

As ros2_control's controller_manager runs its control loop: SCHED_FIFO at a fixed priority
(its default is 50) when the process may, a warning and the normal scheduler when it may not.
Only the thread that calls `enter` (the event loop's, which ticks) becomes real-time, and with
SCHED_RESET_ON_FORK: every thread and process it starts afterwards (the synthesis threads, the
planner and recogniser processes, a browser the operator starts from a shell of the daemon)
starts under SCHED_OTHER, so no other work of the daemon outranks the rest of the machine.

Safety: a real-time thread that busy-loops starves everything of lower priority on its core.
Three things bound that here: (1) one thread only, so it can take at most one core; (2) the
kernel's RT throttling (sched_rt_runtime_us / sched_rt_period_us, 950000 / 1000000 by default)
leaves every other task at least 5 % of each period even then; (3) the loop stays cooperative
(every step of the daemon is bounded: rule budgets, synthesis and planning off the loop), as
without it. `throttling()` reports the kernel's setting; status shows it.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

log = logging.getLogger("rmdb.realtime")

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
    _saved: tuple | None = None        # the thread's policy before `enter`, for `leave`

    def status(self) -> dict:
        return {"requested_priority": self.requested_priority, "policy": self.policy,
                "priority": self.priority, "error": self.error, "throttling": throttling()}

    def leave(self) -> None:
        """Back to the policy the thread had before `enter` (a Runtime run inside a test or a
        bench process must not leave that process real-time)."""
        if self._saved is None:
            return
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
        log.info("event loop at %s priority %d (children and threads: SCHED_OTHER); RT throttling %s",
                 sched.policy, sched.priority, throttling())
    return sched
