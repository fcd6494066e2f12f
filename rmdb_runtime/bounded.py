"""Calls with a wall-time budget, on a persistent daemon worker thread.

Why: code a user can change (episode rules, rule files at import) must not run unbounded on
the event loop, and must not hang a thread that shutdown joins. A `BoundedWorker` runs one
call at a time on its own daemon thread; the caller waits at most `budget_s`. On timeout it
raises `BudgetInterrupt` inside the worker (PyThreadState_SetAsyncExc: this stops pure-Python
loops such as `while True: pass`, but a C call such as time.sleep only sees it when it
returns). If the worker is not back within `grace_s`, it is abandoned (a daemon thread,
never joined, so it never blocks interpreter exit) and a fresh worker takes the next call.
"""

from __future__ import annotations

import asyncio
import ctypes
import itertools
import logging
import queue
import sys
import threading
import time
import traceback

log = logging.getLogger("rmdb.bounded")

DEFAULT_GRACE_S = 0.25

_QUEUED, _RUNNING, _RETURNED, _SKIPPED = "queued", "running", "returned", "skipped"


class BudgetInterrupt(BaseException):
    """Raised inside the worker when its call ran out of time. A BaseException, so the
    `except Exception` of the code being run does not swallow it."""


class BudgetExceeded(TimeoutError):
    """A call did not finish within its budget. `abandoned`: the worker did not come back
    within the grace period and was replaced. `stack`: where the call was when its time ran
    out (traceback.FrameSummary list, innermost last), to name the file and line at fault."""

    def __init__(self, message: str, *, budget_s: float | None, elapsed_s: float,
                 abandoned: bool, stack: list | None = None):
        super().__init__(message)
        self.budget_s = budget_s
        self.elapsed_s = elapsed_s
        self.abandoned = abandoned
        self.stack = stack or []

    def line_in(self, filename: str) -> int | None:
        """The deepest line of `filename` on the stack when time ran out, if any."""
        line = None
        for frame in self.stack:
            if frame.filename == filename:
                line = frame.lineno
        return line


class _Job:
    """One call. The worker fills `ok`/`value`, then calls `notify()` (no Future: a round
    trip must cost tens of microseconds, not hundreds)."""

    __slots__ = ("fn", "args", "notify", "phase", "done", "ok", "value")

    def __init__(self, fn, args, notify):
        self.fn = fn
        self.args = args
        self.notify = notify
        self.phase = _QUEUED
        self.done = False
        self.ok = False
        self.value = None

    def outcome(self):
        if self.ok:
            return self.value
        raise self.value


class _Thread:
    """One worker thread; `abandoned` tells it to exit once its current call returns."""

    def __init__(self, owner: "BoundedWorker", name: str):
        self.owner = owner
        self.current: _Job | None = None
        self.abandoned = False
        self.thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        q, lock = self.owner._queue, self.owner._lock
        while not self.abandoned:
            try:
                job = q.get()
                if job is None:  # close()
                    return
                with lock:
                    if self.abandoned:  # replaced meanwhile: hand the job to the new worker
                        q.put(job)
                        return
                    if job.phase != _QUEUED:  # its caller gave up before it started
                        continue
                    self.current, job.phase = job, _RUNNING
                self._run(job)
            except BudgetInterrupt:  # landed between calls: harmless, nothing to stop
                continue

    def _run(self, job: _Job) -> None:
        try:
            try:
                ok, value = True, job.fn(*job.args)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller as is
                ok, value = False, exc
            self._returned(job)
        except BudgetInterrupt as exc:  # arrived after the call returned, before _returned
            self._returned(job)
            ok, value = False, exc
        job.ok, job.value, job.done = ok, value, True
        try:
            job.notify()
        except RuntimeError:  # the caller's loop is closed: nobody is waiting any more
            pass

    def _returned(self, job: _Job) -> None:
        with self.owner._lock:
            job.phase = _RETURNED
            self.current = None
            if self.owner._interrupted.pop(id(job), None):
                # an interrupt sent while the call ran may still be pending: drop it so it
                # cannot land in the next call
                _set_async_exc(self.thread.ident, None)


def _wake(waiter) -> None:
    if not waiter.done():
        waiter.set_result(None)


def _set_async_exc(ident: int | None, exc_type) -> None:
    if ident is None:
        return
    ctypes.pythonapi.PyThreadState_SetAsyncExc(
        ctypes.c_ulong(ident), ctypes.py_object(exc_type) if exc_type is not None else None)


class BoundedWorker:
    """Runs calls one at a time on a daemon thread, each under a wall-time budget.

    `await worker.run(fn, *args, budget_s=0.2)` from a coroutine, `worker.call(...)` from a
    thread. Both return fn's result or raise its exception; over budget they raise
    `BudgetExceeded` after interrupting (and, if need be, abandoning and replacing) the worker.
    """

    _ids = itertools.count(1)

    def __init__(self, name: str = "rmdb-bounded", grace_s: float = DEFAULT_GRACE_S):
        self.name = name
        self.grace_s = grace_s
        self.timeouts = 0  # calls that exceeded their budget
        self.abandoned = 0  # workers left behind (still stuck, or since returned and gone)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._interrupted: dict[int, bool] = {}
        self._closed = False
        self._worker: _Thread | None = None  # started on first use: idle RuleSets cost no thread

    # ---- public -------------------------------------------------------------------------
    async def run(self, fn, *args, budget_s: float | None = None):
        loop = asyncio.get_running_loop()
        waiter = loop.create_future()
        job = self._submit(fn, args, lambda: loop.call_soon_threadsafe(_wake, waiter))
        t0 = time.perf_counter()
        if not await self._wait(loop, waiter, budget_s, job):
            stack = self._interrupt(job)
            waiter = loop.create_future()
            job.notify = lambda: loop.call_soon_threadsafe(_wake, waiter)  # before reading done:
            if not job.done:  # a worker finishing now then calls the new notify
                await self._wait(loop, waiter, self.grace_s, job)
            raise self._exceeded(job, budget_s, t0, stack, came_back=job.done)
        return job.outcome()

    def call(self, fn, *args, budget_s: float | None = None):
        event = threading.Event()
        job = self._submit(fn, args, event.set)
        t0 = time.perf_counter()
        if event.wait(budget_s):
            return job.outcome()
        stack = self._interrupt(job)
        event.wait(self.grace_s)
        raise self._exceeded(job, budget_s, t0, stack, came_back=job.done)

    def close(self) -> None:
        """Let the current worker exit once idle (a stuck one is simply left behind)."""
        self._closed = True
        self._queue.put(None)

    def status(self) -> dict:
        return {"timeouts": self.timeouts, "abandoned_workers": self.abandoned,
                "worker": self._worker.thread.name if self._worker else None}

    # ---- internals ----------------------------------------------------------------------
    def _submit(self, fn, args, notify) -> _Job:
        if self._closed:
            raise RuntimeError(f"{self.name} is closed")
        job = _Job(fn, args, notify)
        if self._worker is None:
            with self._lock:
                if self._worker is None:
                    self._worker = _Thread(self, f"{self.name}-{next(self._ids)}")
        self._queue.put(job)
        return job

    async def _wait(self, loop, waiter, timeout_s: float | None, job: _Job) -> bool:
        """True when the job finished within timeout_s. A cancelled caller stops the job
        (interrupt, no grace wait) and is cancelled."""
        timer = loop.call_later(timeout_s, _wake, waiter) if timeout_s is not None else None
        try:
            await waiter
        except asyncio.CancelledError:
            self._interrupt(job)
            raise
        finally:
            if timer is not None:
                timer.cancel()
        return job.done

    def _interrupt(self, job: _Job) -> list:
        """Stop `job`: skip it if still queued, else raise BudgetInterrupt in its thread.
        Returns the stack it was at (empty if it had not started)."""
        with self._lock:
            if job.phase == _QUEUED:
                job.phase = _SKIPPED
                return []
            if job.phase != _RUNNING:
                return []
            worker = self._worker
            if worker.current is not job:
                return []
            ident = worker.thread.ident
            frame = sys._current_frames().get(ident)
            stack = traceback.extract_stack(frame) if frame is not None else []
            self._interrupted[id(job)] = True
            _set_async_exc(ident, BudgetInterrupt)
            return stack

    def _exceeded(self, job: _Job, budget_s, t0: float, stack: list, came_back: bool) -> BudgetExceeded:
        self.timeouts += 1
        abandoned = False
        with self._lock:
            if not came_back and job.phase == _RUNNING and self._worker.current is job:
                self._worker.abandoned = True
                self._interrupted.pop(id(job), None)
                self.abandoned += 1
                abandoned = True
                if not self._closed:
                    self._worker = _Thread(self, f"{self.name}-{next(self._ids)}")
        elapsed_s = time.perf_counter() - t0
        what = getattr(job.fn, "__qualname__", repr(job.fn))
        if abandoned:
            msg = (f"{what} did not return within {budget_s} s + {self.grace_s} s grace "
                   "(worker abandoned and replaced)")
            log.warning("%s: %s", self.name, msg)
        else:
            msg = f"{what} exceeded its {budget_s} s budget (interrupted after {elapsed_s:.3f} s)"
        return BudgetExceeded(msg, budget_s=budget_s, elapsed_s=elapsed_s, abandoned=abandoned,
                              stack=stack)
