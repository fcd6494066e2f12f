"""The planners behind one interface: where a transition is planned changes nothing in it."""

import numpy as np
import pytest

from rmdb_runtime.daemon.planners import (InlinePlanner, ThreadPlanner, TransitionRequest,
                                          effective_planner, make_planner)
from rmdb_runtime.motion.planning.transition import TransitionPlanner


@pytest.fixture(scope="module")
def transition(robot, checker):
    return TransitionPlanner(robot, checker, 30.0)


def requests(robot, checker):
    """A near one (blend), a far one (direct) and blocked ones (free ends, straight path
    colliding: the RRT)."""
    ch = robot.part_indices("neck", "torso", "arm_l", "arm_r", "hand_l", "hand_r")
    arms = robot.part_indices("arm_l", "arm_r")
    rng = np.random.default_rng(7)
    pairs = [(robot.neutral, np.clip(robot.neutral + 0.05, robot.lower, robot.upper))]
    far = robot.neutral.copy()
    far[robot.index("neck_yaw")] = 0.6
    pairs.append((robot.neutral, far))
    while len(pairs) < 5:
        qa, qb = robot.neutral.copy(), robot.neutral.copy()
        qa[arms] = rng.uniform(robot.lower[arms], robot.upper[arms])
        qb[arms] = rng.uniform(robot.lower[arms], robot.upper[arms])
        if not (checker.collides(qa) or checker.collides(qb)) and \
                checker.segment_collides(qa, qb, 0.01) is not None:
            pairs.append((qa, qb))
    return [TransitionRequest(qa[ch], np.zeros(ch.size), np.repeat(qb[ch][None], 10, axis=0), 0,
                              robot.neutral.copy(), None, 10, seed, ch)
            for seed, (qa, qb) in enumerate(pairs)]


def test_inline_and_thread_planners_give_the_same_plan_for_the_same_request(robot, checker, transition):
    inline, thread = InlinePlanner(transition), ThreadPlanner(transition)
    methods = set()
    try:
        for req in requests(robot, checker):
            a, b = inline.plan(req), thread.submit(req).result(timeout=30)
            assert a.method == b.method and a.key_frame == b.key_frame
            np.testing.assert_allclose(a.frames, b.frames)
            np.testing.assert_array_equal(a.channels, b.channels)
            methods.add(a.method)
    finally:
        thread.close()
    assert {"blend", "direct", "rrt"} <= methods
    assert not inline.off_loop and thread.off_loop


def test_an_inline_planners_submit_is_already_done(robot, checker, transition):
    future = InlinePlanner(transition).submit(requests(robot, checker)[0])
    assert future.done() and future.result().method in ("blend", "direct", "rrt")


def test_the_virtual_clock_plans_inline_and_blend_means_no_planner(robot, checker):
    assert effective_planner("process", virtual_clock=True) == "inline"
    assert effective_planner("thread", virtual_clock=True) == "inline"
    assert effective_planner("process", virtual_clock=False) == "process"
    assert effective_planner("blend", virtual_clock=True) == "blend"
    assert make_planner("blend", robot, checker, 30.0, None) is None
    assert isinstance(make_planner("inline", robot, checker, 30.0, None), InlinePlanner)
    with pytest.raises(ValueError, match="unknown"):
        make_planner("quantum", robot, checker, 30.0, None)


def test_gestures_asked_for_faster_than_plans_land_still_move_and_the_latest_plays(robot, checker, transition):
    """A client streaming gestures at 30 Hz (one per tick): the plan in flight lands and the
    newest request is planned next, instead of each request replacing the last forever."""
    import asyncio

    from rmdb_runtime.clock import VirtualClock
    from rmdb_runtime.config import ExecutorConfig
    from rmdb_runtime.daemon.executor import Executor
    from rmdb_runtime.drivers import make_driver
    from rmdb_runtime.motiondb.library import GestureLibrary

    from conftest import REPO

    lib = GestureLibrary(robot, REPO / "database" / "gestures", 30.0)
    names = ["YES", "NO", "BOW", "SPREAD_BOTH", "FLEX_MUSCLE"]

    async def main():
        clock = VirtualClock()
        driver = make_driver("mock", robot, {}, clock=clock)
        driver.open()
        thread = ThreadPlanner(transition)
        ex = Executor(robot, driver, clock, ExecutorConfig(planner="thread"), thread)
        handles = []
        try:
            for k in range(60):                        # a new gesture every tick for 2 s
                handles.append(ex.play(lib.synthesize(names[k % len(names)])))
                ex.tick()
                await asyncio.sleep(0.005)              # the planner thread gets to work
            last = handles[-1]
            for _ in range(300):
                ex.tick()
                await asyncio.sleep(0.001)
                if last.started_tick is not None:
                    break
        finally:
            thread.close()
        return ex, handles

    ex, handles = asyncio.run(main())
    started = [h for h in handles if h.started_tick is not None]
    assert sum(ex.stats.transitions.values()) >= 5         # motion started again and again
    assert handles[-1].started_tick is not None            # and the newest request plays
    assert len(started) >= 5
