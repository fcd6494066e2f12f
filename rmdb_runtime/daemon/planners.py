"""Transition planning off the event loop, in a worker process.

A worker thread shares the GIL with the loop: the pure-Python parts of planning (spline fits,
verification loops) then delay ticks by up to the interpreter's switch interval. A process
does not, so `executor.planner: process` is the default for the daemon. The worker builds its
own TransitionPlanner from the robot description once (numba kernels load from the on-disk
cache) and answers plan requests; results are plain arrays, so the round trip costs ~1 ms.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import Future, ProcessPoolExecutor

_worker = None


def _watch_parent(parent_pid: int) -> None:
    """Exit when the daemon is gone, however it died (a SIGKILL leaves no one to tell us)."""
    import os
    import time

    while True:
        time.sleep(0.5)
        if os.getppid() != parent_pid:
            os._exit(0)


def _init(description_path: str, rate_hz: float, transition_config, parent_pid: int) -> None:
    global _worker
    import threading

    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True,
                     name="rmdb-parent-watch").start()
    from ..motion.planning.transition import TransitionPlanner
    from ..robot import load_description
    from ..robot.collision import SelfCollisionChecker

    robot = load_description(description_path)
    checker = SelfCollisionChecker(robot)
    checker.warm_up()
    _worker = TransitionPlanner(robot, checker, rate_hz, transition_config)


def _plan(args: tuple, kwargs: dict):
    return _worker.plan(*args, **kwargs)


def _ping() -> bool:
    return _worker is not None


class ProcessPlanner:
    """submit(*args, **kwargs) -> Future of TransitionPlanner.plan(*args, **kwargs)."""

    def __init__(self, description_path, rate_hz: float, transition_config):
        ctx = multiprocessing.get_context("spawn")  # no fork of a threaded, running loop
        import os

        self.pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_init,
                                        initargs=(str(description_path), rate_hz, transition_config,
                                                  os.getpid()))

    def warm_up(self, timeout_s: float = 120.0) -> None:
        """Start the worker and wait until its planner is built."""
        self.pool.submit(_ping).result(timeout=timeout_s)

    def submit(self, *args, **kwargs) -> Future:
        return self.pool.submit(_plan, args, kwargs)

    def close(self) -> None:
        """Stop the worker: politely, then for sure (a plan in progress is abandoned)."""
        processes = list(getattr(self.pool, "_processes", {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            p.join(timeout=1.0)
            if p.is_alive():
                p.terminate()
                p.join(timeout=1.0)
