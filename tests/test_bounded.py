"""The bounded worker on its own: budgets, interrupts, abandoned workers, prompt exit."""

import asyncio
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from rmdb_runtime.bounded import BoundedWorker, BudgetExceeded

from conftest import REPO


def _spin():
    while True:
        pass


def test_a_call_within_budget_returns_its_value_and_its_exceptions():
    w = BoundedWorker(grace_s=0.2)
    assert w.call(lambda a, b: a + b, 2, 3, budget_s=1.0) == 5
    with pytest.raises(ZeroDivisionError):
        w.call(lambda: 1 / 0, budget_s=1.0)
    assert asyncio.run(w.run(lambda: "async", budget_s=1.0)) == "async"
    assert w.timeouts == 0


def test_budget_hit_interrupts_a_pure_python_while_true_and_keeps_the_worker():
    w = BoundedWorker(grace_s=0.5)
    assert w.status()["worker"] is None  # no thread until the first call
    w.call(int, budget_s=1.0)
    first = w.status()["worker"]
    t0 = time.perf_counter()
    with pytest.raises(BudgetExceeded) as info:
        w.call(_spin, budget_s=0.05)
    assert time.perf_counter() - t0 < 0.5
    assert not info.value.abandoned and info.value.line_in(__file__) is not None
    assert w.status()["worker"] == first and w.abandoned == 0
    assert w.call(lambda: "next", budget_s=1.0) == "next"  # the same worker, usable again


def test_an_interrupt_is_not_swallowed_by_except_exception():
    def stubborn():
        while True:
            try:
                while True:
                    pass
            except Exception:  # noqa: BLE001 - what careless rule code does
                pass

    w = BoundedWorker(grace_s=0.5)
    with pytest.raises(BudgetExceeded) as info:
        w.call(stubborn, budget_s=0.05)
    assert not info.value.abandoned


def test_a_sleeping_call_is_abandoned_and_a_fresh_worker_replaces_it():
    w = BoundedWorker(grace_s=0.1)
    w.call(int, budget_s=1.0)
    first = w.status()["worker"]
    release = threading.Event()
    t0 = time.perf_counter()
    with pytest.raises(BudgetExceeded) as info:
        w.call(release.wait, 10, budget_s=0.05)  # a C-level wait: the interrupt cannot land
    assert time.perf_counter() - t0 < 1.0
    assert info.value.abandoned and w.abandoned == 1
    assert w.status()["worker"] != first
    assert w.call(lambda: "fresh", budget_s=1.0) == "fresh"
    release.set()  # the old worker returns, sees it was abandoned and exits
    time.sleep(0.1)
    assert first not in [t.name for t in threading.enumerate()]
    assert w.call(lambda: "still", budget_s=1.0) == "still"


def test_async_run_over_budget_leaves_the_loop_free():
    w = BoundedWorker(grace_s=0.1)

    async def main():
        ticks = 0

        async def ticker():
            nonlocal ticks
            while True:
                ticks += 1
                await asyncio.sleep(0.01)

        t = asyncio.create_task(ticker())
        with pytest.raises(BudgetExceeded):
            await w.run(time.sleep, 0.5, budget_s=0.05)
        t.cancel()
        return ticks

    assert asyncio.run(main()) >= 8  # the loop ticked through budget + grace


def test_a_process_with_a_hung_job_exits_promptly():
    code = textwrap.dedent("""
        import asyncio, time
        from rmdb_runtime.bounded import BoundedWorker, BudgetExceeded
        w = BoundedWorker(grace_s=0.05)
        def spin():
            while True:
                try:
                    while True:
                        pass
                except BaseException:
                    pass
        for fn in (spin, lambda: time.sleep(60)):
            try:
                asyncio.run(w.run(fn, budget_s=0.05))
            except BudgetExceeded:
                pass
        print("done", w.abandoned)
    """)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=20)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["done", "2"]
    assert time.perf_counter() - t0 < 10
