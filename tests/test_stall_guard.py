"""The stall guard: when the tick loop stops, the driver still gets hold frames, from a
thread, on the real clock; and the wire-level velocity limit of every driver."""

import asyncio
import time

import numpy as np
import pytest

from rmdb_runtime.drivers import make_driver
from rmdb_runtime.clock import MonotonicClock
from rmdb_runtime.daemon.executor import Executor, ExecutorConfig

pytestmark = pytest.mark.realclock


def _ticking_executor(robot):
    """A mock robot and an executor on the real clock, numba compiled before ticking (as the
    daemon does), so the first ticks are not late."""
    clock = MonotonicClock()
    driver = make_driver("mock", robot, {}, clock=clock)
    driver.open()
    driver.warm_up()
    return driver, Executor(robot, driver, clock, ExecutorConfig(planner="blend"))


def test_a_blocked_loop_still_sends_hold_frames_from_the_guard_thread(robot):
    driver, ex = _ticking_executor(robot)

    async def main():
        task = asyncio.create_task(ex.run())
        await asyncio.sleep(0.3)
        before = driver.health()
        time.sleep(1.0)                       # the loop is blocked: no tick for a second
        during = driver.health()
        await asyncio.sleep(0.3)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return before, during

    before, during = asyncio.run(main())
    status = ex.status()["stall_guard"]
    assert before.hold_frames == 0
    # 1 s blocked, the guard holds after 5 missing ticks and then sends one frame per tick
    assert 15 <= during.hold_frames - before.hold_frames <= 30
    assert status["stalls"] == 1 and 0.9 <= status["longest_stall_s"] < 1.5
    assert during.frames_over_velocity == 0
    driver.close()


def test_the_guard_is_quiet_while_ticks_come(robot):
    driver, ex = _ticking_executor(robot)

    async def main():
        task = asyncio.create_task(ex.run())
        await asyncio.sleep(1.0)
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)

    asyncio.run(main())
    assert driver.health().hold_frames == 0 and ex.status()["stall_guard"]["stalls"] == 0
    driver.close()


def test_a_driver_never_puts_a_step_over_the_velocity_limit_on_the_wire(robot):
    d = make_driver("serial", robot, {"url": "loop://"}, rate_hz=30.0)
    d.open()
    step = robot.velocity_limit / 30.0
    assert d.write(robot.neutral)
    assert d.write(robot.neutral + 1.0)                  # a step far over the limit
    sent = d.last_sent()
    assert np.all(np.abs(sent - robot.neutral) <= step + 1e-9)
    assert d.health().frames_over_velocity == 1
    assert d.hold() and np.array_equal(d.last_sent(), sent) and d.health().hold_frames == 1
    d.close()
