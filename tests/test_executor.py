import asyncio
import time

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from rmdb_runtime.drivers import make_driver
from rmdb_runtime.clock import VirtualClock
from rmdb_runtime.errors import HoldError
from rmdb_runtime.daemon.executor import Executor, ExecutorConfig
from rmdb_runtime.motiondb.library import GestureLibrary
from rmdb_runtime.motion.trajectory import Trajectory

from conftest import REPO


def make(robot, **cfg):
    clock = VirtualClock()
    driver = make_driver("mock", robot, {}, clock=clock)
    driver.open()
    ex = Executor(robot, driver, clock, ExecutorConfig(**cfg))
    return clock, driver, ex


def library(robot):
    return GestureLibrary(robot, REPO / "database" / "gestures", 30.0)


def run(coro):
    return asyncio.run(coro)


def test_ten_minutes_of_motion_run_in_seconds_deterministically(robot):
    lib = library(robot)

    async def session():
        clock, driver, ex = make(robot)
        task = asyncio.create_task(ex.run())
        rng = np.random.default_rng(0)
        names = [n for n in lib.names() if lib.layer_of(n) == "gesture"]
        gaps = rng.uniform(0.5, 9.5, 120)
        gaps *= 590.0 / gaps.sum()  # a gesture every ~5 s, many interrupted mid-way
        for gap in gaps:
            ex.play(lib.synthesize(names[rng.integers(len(names))]))
            await clock.advance(float(gap))
        await clock.advance(600.0 - clock.now())
        task.cancel()
        return ex.stats.n, driver.recording()["commanded"][-200:].copy(), ex.status()

    t0 = time.perf_counter()
    n1, rec1, status = run(session())
    wall = time.perf_counter() - t0
    n2, rec2, _ = run(session())
    assert n1 == n2 == 18001  # 600 s at 30 Hz, first tick at t=0
    assert np.array_equal(rec1, rec2)  # bit-for-bit the same run
    assert wall < 20.0  # ~1-2 s on these machines; generous for noisy CI
    assert status["missed"] == 0


def test_ticks_follow_absolute_deadlines(robot):
    async def main():
        clock, driver, ex = make(robot)
        task = asyncio.create_task(ex.run())
        await clock.advance(10.0)
        task.cancel()
        t = driver.recording()["t_s"]
        assert np.allclose(np.diff(t), 1 / 30)
        assert np.isclose(t[-1], 10.0)

    run(main())


def test_a_stall_counts_missed_ticks_and_reanchors_without_burst(robot):
    async def main():
        clock, driver, ex = make(robot)
        task = asyncio.create_task(ex.run())
        await clock.advance(1.0)
        # the process freezes for 0.25 s: time moves on while no one runs
        clock._now += 0.25
        await clock.advance(1.0)
        task.cancel()
        t = driver.recording()["t_s"]
        gaps = np.diff(t)
        # deadlines 1.033 .. 1.233 passed during the stall: the late tick serves one, 6 are lost
        assert ex.stats.missed == 6
        assert gaps.min() > 1 / 30 - 1e-9  # no burst of catch-up ticks
        assert np.count_nonzero(gaps > 1 / 30 + 1e-9) == 1  # one long gap, then regular again

    run(main())


def _vel(frames):
    return np.diff(frames, axis=0) * 30


def _norm_acc(robot, frames):
    """Per-tick velocity change of each channel as a fraction of its velocity limit."""
    return np.abs(np.diff(_vel(frames), axis=0)) / robot.velocity_limit


def _alone(robot, lib, name):
    clock, driver, ex = make(robot)
    ex.play(lib.synthesize(name))
    return np.array([ex.tick() for _ in range(150)])


@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=1, max_value=80), st.sampled_from(["SPREAD_BOTH", "BOW", "YES", "NO"]))
def test_interrupt_at_any_tick_is_position_and_velocity_continuous(robot, at_tick, nxt):
    lib = library(robot)

    async def main():
        clock, driver, ex = make(robot)
        first = ex.play(lib.synthesize("BYEBYE"))
        frames = [ex.tick() for _ in range(at_tick)]
        second = ex.play(lib.synthesize(nxt))
        frames += [ex.tick() for _ in range(150)]
        f = np.array(frames)
        v = _vel(f)
        # velocity stays within limits, and the clamp never had to act: the blend length is
        # chosen so the hand-over itself respects the limits (eq. 3.11 with m fitted)
        assert np.all(np.abs(v) <= robot.velocity_limit + 1e-9)
        assert ex.stats.clamped_ticks == 0
        # no velocity jump beyond what the gestures themselves contain (per channel, / v_max)
        own = max(_norm_acc(robot, _alone(robot, lib, n)).max() for n in ("BYEBYE", nxt))
        window = _norm_acc(robot, f)[max(0, at_tick - 2):at_tick + second.blend_frames + 2]
        assert window.max() <= 1.25 * own
        assert first.outcome == "interrupted"
        # after the blend the executor follows the new gesture exactly
        traj = second.trajectory
        m = second.blend_frames
        assert m >= ex.config.blend_frames
        k = at_tick + m + 2
        if k < at_tick + traj.n_frames:
            assert np.allclose(f[k, traj.channels], traj.positions[k - at_tick], atol=1e-6)

    run(main())


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (12, 42), elements=st.floats(-10, 10, allow_nan=False)),
       st.sampled_from([0, 10]))
def test_every_frame_is_clamped_to_position_and_velocity_limits(robot, raw, blend_frames):
    async def main():
        clock, driver, ex = make(robot, blend_frames=blend_frames)
        ex.play(Trajectory("wild", np.arange(13, 42), raw[:, 13:], 30.0))
        ex.play(Trajectory("wild-face", robot.indices(["brow_l", "mouth_open"]), raw[:, :2], 30.0), "face")
        prev = ex.position.copy()
        for _ in range(40):
            f = ex.tick()
            assert np.all(f >= robot.lower - 1e-12) and np.all(f <= robot.upper + 1e-12)
            assert np.all(np.abs(f - prev) <= robot.velocity_limit / 30 + 1e-9)
            prev = f
        sent = driver.recording()["commanded"]
        assert np.all(sent >= robot.lower - 1e-12) and np.all(sent <= robot.upper + 1e-12)
        body = raw[:, 13:]
        if blend_frames == 0 and (np.any(body > robot.upper[13:]) or np.any(body < robot.lower[13:])):
            # without a blend the raw frames reach the clamp directly: it must act and count
            assert ex.stats.clamped_ticks > 0 and ex.stats.clamp_position > 0

    run(main())


def test_layer_lets_go_smoothly_back_to_what_is_below(robot):
    lib = library(robot)

    async def main():
        clock, driver, ex = make(robot)
        g = ex.play(lib.synthesize("GAZE", {"phi": 0.8}), "gaze")
        frames = [ex.tick() for _ in range(60)]   # beyond pi/6 the head turns the whole way (app. B)
        i = robot.index("neck_yaw")
        assert frames[-1][i] > 0.5  # the gaze layer holds the head toward phi
        g.cancel()
        frames += [ex.tick() for _ in range(40)]
        yaw = np.array(frames)[:, i]
        assert abs(yaw[-1] - robot.neutral[i]) < 1e-6  # handed back to the base pose
        assert np.abs(np.diff(yaw, 2)).max() < 0.02  # without a kink
        assert g.outcome == "completed"  # reached its target before being let go

    run(main())


def test_gesture_layer_overrides_gaze_on_the_neck_and_gives_it_back(robot):
    lib = library(robot)

    async def main():
        clock, driver, ex = make(robot)
        ex.play(lib.synthesize("GAZE", {"phi": 0.6}), "gaze")
        for _ in range(30):
            ex.tick()
        i = robot.index("neck_yaw")
        gaze_yaw = ex.position[i]
        nod = ex.play(lib.synthesize("NO"))
        frames = [ex.tick() for _ in range(nod.trajectory.n_frames + 30)]
        assert nod.outcome == "completed"
        assert abs(frames[-1][i] - gaze_yaw) < 1e-6  # gaze resumes where it was

    run(main())


def test_stop_holds_immediately_and_an_operators_gesture_resumes(robot):
    lib = library(robot)

    async def main():
        clock, driver, ex = make(robot)
        h = ex.play(lib.synthesize("SPREAD_BOTH"))
        for _ in range(15):
            ex.tick()
        ex.stop()
        held = ex.position.copy()
        for _ in range(10):
            assert np.array_equal(ex.tick(), held)
        assert h.outcome == "stopped" and ex.holding and driver.holding is False
        with pytest.raises(HoldError, match="refused until an operator resumes"):
            ex.play(lib.synthesize("NO"))              # a rule's gesture cannot lift the hold
        assert ex.holding and np.array_equal(ex.tick(), held)
        h2 = ex.play(lib.synthesize("YES"), resume=True)
        assert not ex.holding
        for _ in range(h2.trajectory.n_frames + 40):
            ex.tick()
        assert h2.outcome == "completed"
        assert np.allclose(ex.position, robot.neutral, atol=1e-6)

    run(main())


def test_not_interruptible_waits_for_the_current_gesture(robot):
    lib = library(robot)

    async def main():
        clock, driver, ex = make(robot, interruptible=False)
        a = ex.play(lib.synthesize("YES"))
        b = ex.play(lib.synthesize("NO"))
        ticks = 0
        while not b.done():
            ex.tick()
            ticks += 1
        assert a.outcome == "completed" and b.outcome == "completed"
        assert ticks >= a.trajectory.n_frames + b.trajectory.n_frames

    run(main())


def test_ease_to_neutral_respects_velocity_limits(robot):
    async def main():
        clock, driver, ex = make(robot)
        task = asyncio.create_task(ex.run())
        pump = asyncio.create_task(clock.run())
        ex.play(Trajectory("reach", robot.indices(["shoulder_pitch_l"]), [[2.5]] * 90, 30.0))
        await clock.sleep(3.0)
        outcome = await ex.ease_to_neutral(1.0)
        assert outcome == "completed"
        assert np.allclose(ex.position, robot.neutral)
        f = driver.recording()["commanded"]
        assert np.all(np.abs(np.diff(f, axis=0)) * 30 <= robot.velocity_limit + 1e-9)
        task.cancel()
        pump.cancel()

    run(main())


def test_driver_fault_ends_in_a_safe_hold(robot):
    async def main():
        clock = VirtualClock()
        driver = make_driver("serial", robot, {"url": "loop://"}, clock=clock)
        driver.open()
        ex = Executor(robot, driver, clock, ExecutorConfig())
        lib = library(robot)
        ex.play(lib.synthesize("SPREAD_BOTH"))
        for _ in range(10):
            ex.tick()
        driver.port.close()  # the port dies under the driver
        for _ in range(3):
            ex.tick()
        assert ex.holding and "driver fault" in ex.hold_reason
        assert ex.stats.write_failures >= 1

    run(main())


def test_an_operator_stop_is_named_first_through_a_driver_fault_and_its_reconnection(robot):
    """The lab tester's case: `rmdb status` said "reconnected" while an operator's stop held;
    the operator's stop is what holds the robot, so the hold reason says it first."""
    from rmdb_runtime.cli.status_text import status_lines

    async def main():
        clock = VirtualClock()
        driver = make_driver("serial", robot, {"url": "loop://", "reconnect_initial_s": 0.01}, clock=clock)
        driver.open()
        ex = Executor(robot, driver, clock, ExecutorConfig())
        ex.tick()
        ex.stop("stop command", operator=True)
        driver.port.close()                 # the link drops while the operator's stop holds
        for _ in range(2):
            ex.tick()
        assert ex.hold_reason.startswith("stop command") and "driver fault" in ex.hold_reason
        await clock.advance(0.02)
        for _ in range(3):
            ex.tick()                       # the driver reconnects
        assert driver.state == "ok" and ex.reconnections == 1
        assert ex.holding and ex.hold_reason.startswith("stop command (operator stop; since then: ")
        assert "reconnected" in ex.hold_reason
        status = {"pid": 1, "uptime_s": 1.0, "rss_mb": 1.0, "clock": "virtual",
                  "driver": driver.health().as_dict(),
                  "executor": dict(ex.status(), layers={"gesture": None})}
        lines = status_lines(status)
        assert lines[1].startswith("HOLDING: stop command (operator stop;")   # before the driver's line
        assert lines[2].startswith("driver serial: ok")
        assert ex.status()["operator_hold"] == "stop command"
        ex.resume()
        assert not ex.holding and ex.operator_hold is None and ex.hold_reason is None
        ex.stop("driver fault: gone")       # not an operator's stop: said as it is
        assert ex.hold_reason == "driver fault: gone"

    run(main())
