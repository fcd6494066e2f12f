"""The one source of time: a real monotonic clock, or a virtual clock for tests and demos.

Everything that waits (executor ticks, the mock robot's physics, scripted scenarios) asks a
`Clock`, so a test can run ten minutes of motion in about a second, deterministically.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from abc import ABC, abstractmethod


class Clock(ABC):
    realtime = False  # True when this clock's seconds are wall-clock seconds

    @abstractmethod
    def now(self) -> float:
        """Seconds on this clock's time line (monotonic)."""

    @abstractmethod
    async def sleep_until(self, deadline: float) -> None:
        """Return at (never before) `deadline` on this clock, having yielded to the loop at
        least once (DESIGN: liveness), however far in the past `deadline` is."""

    async def sleep(self, seconds: float) -> None:
        await self.sleep_until(self.now() + seconds)

    async def charge(self, seconds: float) -> None:
        """Work that took `seconds` (its CPU time) on the loop: on a clock whose time passes
        by itself it has passed already; a VirtualClock that charges compute sleeps it."""

    async def run_blocking(self, fn, *args, worker=None, budget_s: float | None = None):
        """Run a blocking call (synthesis, file I/O) in a worker thread; the loop keeps going.

        With `worker` (a bounded.BoundedWorker, or anything with the same `run`), the call
        goes to that worker under `budget_s` of wall time instead of asyncio's default
        executor, whose threads shutdown joins: code that may hang (rules) goes there."""
        if worker is None:
            return await asyncio.to_thread(fn, *args)
        return await worker.run(fn, *args, budget_s=budget_s)


class MonotonicClock(Clock):
    """Wall time from time.monotonic(), the same time line as asyncio's loop.time().

    asyncio's timers wake up to ~1 ms late (epoll timeouts are whole milliseconds), so the
    last `spin_s` before a deadline is spent yielding to the loop (other ready tasks still
    run) instead of sleeping: ticks land within microseconds for ~3% of one core at 30 Hz.
    """

    realtime = True

    def __init__(self, spin_s: float = 0.0015):
        self.spin_s = spin_s

    def now(self) -> float:
        return time.monotonic()

    async def sleep_until(self, deadline: float) -> None:
        """Every call yields to the loop at least once, even for a deadline already past: a
        caller that loops on a stale deadline then shares the loop instead of freezing it."""
        delay = deadline - time.monotonic() - self.spin_s
        await asyncio.sleep(max(delay, 0.0))
        # never return before the deadline; yield (not block) while waiting for it
        while time.monotonic() < deadline:
            await asyncio.sleep(0)


MAX_SETTLE_TURNS = 1000   # bound on extra turns while callbacks are ready (a task that spins on sleep(0))


class VirtualClock(Clock):
    """Simulated time that only moves when told to (`advance`) or when everyone sleeps (`run`).

    Sleepers are woken in deadline order, ties in the order they went to sleep; after each
    wake-up the loop is given `settle_yields` turns, and more while callbacks are ready, so the
    woken tasks reach their next await before time moves on. Work handed to `run_blocking` holds time still until it returns (as
    if it took no time), so nothing depends on wall time and runs are deterministic.

    With `charge_compute`, work is charged instead (`rmdb demo`, `rmdb experiment`): time
    still stands still while it runs, then its caller sleeps the CPU time it took (its
    thread's: what the computation costs, not what other processes on a shared machine
    cost it; waits for disk are not charged), so its result arrives as late in simulated
    time as it would on the robot while everything else (the executor's ticks) goes on
    meanwhile. `charge()` does the same for work done on the loop; `charged_s` sums it.
    """

    def __init__(self, start: float = 0.0, settle_yields: int = 4, charge_compute: bool = False):
        self.charge_compute = charge_compute
        self.charged_s = 0.0
        self._now = float(start)
        self._sleepers: list[tuple[float, int, asyncio.Future]] = []
        self._seq = itertools.count()
        self._settle_yields = settle_yields
        self._wakeup: asyncio.Event | None = None
        self._busy = 0  # run_blocking calls in flight: time stands still meanwhile

    def now(self) -> float:
        return self._now

    async def sleep_until(self, deadline: float) -> None:
        if deadline <= self._now:
            await asyncio.sleep(0)
            return
        fut = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (deadline, next(self._seq), fut))
        if self._wakeup is not None:
            self._wakeup.set()
        await fut

    async def charge(self, seconds: float) -> None:
        if self.charge_compute and seconds > 0:
            self.charged_s += seconds
            await self.sleep(seconds)

    async def run_blocking(self, fn, *args, worker=None, budget_s: float | None = None):
        took = [0.0]

        def timed(*a):
            t0 = time.thread_time()
            try:
                return fn(*a)
            finally:
                took[0] = time.thread_time() - t0

        self._busy += 1  # a budget is wall time: simulated time stands still meanwhile too
        try:
            result = await super().run_blocking(timed if self.charge_compute else fn, *args,
                                                worker=worker, budget_s=budget_s)
        finally:
            self._busy -= 1
            if self._wakeup is not None:
                self._wakeup.set()
        await self.charge(took[0])
        return result

    async def _wait_idle(self) -> None:
        while self._busy:
            await asyncio.sleep(0.001)

    async def _settle(self) -> None:
        """Give the loop `settle_yields` turns, then more while it still has callbacks ready:
        a chain of wake-ups longer than the fixed turns (a cancelled interaction's task ending,
        then its successor starting and reaching its first await) must finish before time
        moves, or the successor's work is dated at the next sleeper's deadline (a tick later:
        measured, every interrupting answer of the demo was one tick slower)."""
        for _ in range(self._settle_yields):
            await asyncio.sleep(0)
        ready = getattr(asyncio.get_running_loop(), "_ready", None)   # asyncio's ready queue
        for _ in range(MAX_SETTLE_TURNS):
            if not ready:
                return
            await asyncio.sleep(0)

    def _wake_next(self) -> None:
        deadline, _, fut = heapq.heappop(self._sleepers)
        self._now = max(self._now, deadline)
        if not fut.done():
            fut.set_result(None)

    async def advance(self, seconds: float) -> None:
        """Move time forward by `seconds`, waking every sleeper due on the way, in order."""
        target = self._now + seconds
        await self._settle()
        await self._wait_idle()
        while self._sleepers and self._sleepers[0][0] <= target:
            self._wake_next()
            await self._settle()
            await self._wait_idle()
        self._now = max(self._now, target)
        await self._settle()

    async def run(self, speed: float | None = None) -> None:
        """Drive time forever: jump to the next deadline whenever the loop has settled.

        With `speed` set, each jump also waits (jump / speed) seconds of wall time, so a demo
        can run at, say, 4x real time; with None it runs as fast as the CPU allows.
        """
        self._wakeup = asyncio.Event()
        while True:
            await self._settle()
            if not self._sleepers or self._busy:
                self._wakeup.clear()
                await self._wakeup.wait()
                continue
            if speed:
                gap = self._sleepers[0][0] - self._now
                if gap > 0:
                    await asyncio.sleep(gap / speed)
            self._wake_next()


def make_clock(kind: str) -> Clock:
    if kind in ("real", "monotonic"):
        return MonotonicClock()
    if kind == "virtual":
        return VirtualClock()
    raise ValueError(f"unknown clock {kind!r} (expected 'real' or 'virtual')")
