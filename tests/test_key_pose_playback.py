"""A gesture played through a transition keeps what follows its first key pose (thesis 3.5.4,
Fig. 3.10): BYEBYE_BOTH, the goodbye rule's gesture, waves (issue 13, item 9: its key pose was
its last frame, so a transition skipped the whole wave)."""

import asyncio
import json
import time

import numpy as np
import pytest

from rmdb_runtime.drivers import make_driver
from rmdb_runtime.clock import VirtualClock
from rmdb_runtime.daemon.executor import Executor, ExecutorConfig
from rmdb_runtime.daemon.planners import InlinePlanner
from rmdb_runtime.motiondb.library import GestureLibrary
from rmdb_runtime.motion.planning.transition import TransitionPlanner
from rmdb_runtime.robot.kinematics import marker

from conftest import REPO, rmdb, write_config
from daemon_process import running_daemon



@pytest.fixture(scope="module")
def lib(robot):
    return GestureLibrary(robot, REPO / "database" / "gestures", 30.0, REPO / "database" / "motion")


def played_after_key_s(traj) -> float:
    """What of a gesture is played after its key pose: a --wait lasts at least that (the
    transition goes to the key pose, thesis 3.5.4, and --wait returns at the end)."""
    return traj.duration_s - traj.key_frames[0] / traj.rate_hz


def make(robot, checker):
    clock = VirtualClock()
    driver = make_driver("mock", robot, {}, clock=clock)
    driver.open()
    ex = Executor(robot, driver, clock, ExecutorConfig(), InlinePlanner(TransitionPlanner(robot, checker, 30.0)))
    return clock, ex


def _waves(hand_x_m: np.ndarray) -> int:
    """Direction reversals of the hand's lateral motion (a wave is several)."""
    v = np.diff(hand_x_m)
    v = v[np.abs(v) > 1e-4]
    return int(np.count_nonzero(np.diff(np.sign(v))))


def test_byebye_both_interrupting_a_gesture_still_plays_its_wave(robot, checker, lib):
    async def main():
        clock, ex = make(robot, checker)
        ex.play(lib.synthesize("SPREAD_BOTH"))
        for _ in range(20):
            ex.tick()
        traj = lib.synthesize("BYEBYE_BOTH")
        h = ex.play(traj)
        frames = []
        while not h.done():
            frames.append(ex.tick())
        return np.array(frames), h, traj

    frames, h, traj = asyncio.run(main())
    assert h.outcome == "completed"
    # everything from the first key pose on is played (3.5.4), the hand-over before it
    assert len(frames) >= traj.n_frames - traj.key_frames[0], (len(frames), traj.n_frames)
    after = frames[h.blend_frames:]                       # past the hand-over
    for side in ("l", "r"):
        hand = marker(robot, after, f"hand_{side}")
        assert np.ptp(hand[:, 0]) > 0.15                  # the hand sweeps side to side...
        assert _waves(hand[:, 0]) >= 6                    # ...back and forth, several times


def test_byebye_both_wait_completes_after_most_of_the_gesture(robot, checker, lib):
    async def main():
        clock, ex = make(robot, checker)
        task = asyncio.create_task(ex.run())
        traj = lib.synthesize("BYEBYE_BOTH")
        await clock.advance(0.5)
        t0 = clock.now()
        h = ex.play(traj)
        done = asyncio.ensure_future(h.wait())
        while not done.done():
            await clock.advance(1 / 30)
        task.cancel()
        return done.result(), clock.now() - t0, traj

    outcome, waited_s, traj = asyncio.run(main())
    assert outcome == "completed"
    assert waited_s >= played_after_key_s(traj), (waited_s, traj.duration_s)   # was 1.6 s of 13.3 s


@pytest.mark.realclock
def test_rmdb_gesture_byebye_both_wait_returns_completed_after_the_wave(tmp_path, lib):
    # no idle rule firing mid-wave (it would interrupt it, as it should)
    cfg = write_config(tmp_path, **{"rules.idle_s": 1000.0})
    with running_daemon(cfg, tmp_path / "control.sock"):
        t0 = time.monotonic()
        r = rmdb("--config", str(cfg), "gesture", "BYEBYE_BOTH", "--wait", "--json", "-", timeout=120)
        waited_s = time.monotonic() - t0
        assert r.returncode == 0, r.stderr           # past the CLI's default 10 s request timeout
        result = json.loads(r.stdout)
        assert result["outcome"] == "completed"
        traj = lib.synthesize("BYEBYE_BOTH")
        assert result["duration_s"] == pytest.approx(traj.duration_s)
        assert waited_s >= played_after_key_s(traj)    # was 1.6 s of 13.3 s
