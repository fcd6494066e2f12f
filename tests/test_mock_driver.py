import numpy as np

from rmdb_runtime.drivers import make_driver
from rmdb_runtime.clock import VirtualClock


class _StepClock(VirtualClock):
    def set(self, t):
        self._now = t


def _run(robot, frames, dt=1 / 30, **opts):
    clock = _StepClock()
    d = make_driver("mock", robot, opts, clock=clock)
    d.open()
    measured = []
    for k, f in enumerate(frames):
        clock.set(k * dt)
        d.write(f)
        measured.append(d.read())
    return d, np.array(measured)


def test_measured_position_lags_a_step_command_then_settles(robot):
    i = robot.index("elbow_l")
    target = robot.pose({"elbow_l": 2.0})
    d, meas = _run(robot, [target] * 60, time_constant_s=0.12, damping_ratio=0.9)
    e = meas[:, i]
    assert e[1] < 1.45  # one tick after the step the arm has barely moved (neutral is 1.35)
    assert np.all(np.diff(e[:20]) >= -1e-9)  # approaches monotonically (damped)
    assert abs(e[-1] - 2.0) < 0.01  # and settles on the command
    rec = d.recording()
    assert rec["commanded"].shape == rec["measured"].shape == (60, 42)


def test_rate_limit_bounds_measured_velocity(robot):
    i = robot.index("shoulder_pitch_l")
    target = robot.pose({"shoulder_pitch_l": 2.5})
    _, meas = _run(robot, [target] * 30, rate_limit_scale=1.0)
    vel = np.diff(meas[:, i]) * 30
    assert vel.max() <= robot.velocity_limit[i] + 1e-9
    assert vel.max() > 0.8 * robot.velocity_limit[i]  # the limit is actually reached


def test_measured_positions_saturate_at_the_limits(robot):
    d, meas = _run(robot, [robot.upper] * 90, time_constant_s=0.05, damping_ratio=0.3)
    # an underdamped cylinder would overshoot: the hard stops keep it inside the limits
    assert np.all(meas <= robot.upper + 1e-12) and np.all(meas >= robot.lower - 1e-12)


def test_driver_clamps_commands_it_is_given(robot):
    d, _ = _run(robot, [robot.upper + 1.0])
    assert np.all(d.command <= robot.upper)
    assert d.health().frames_clamped == 1


def test_recording_is_saved_atomically_as_npz(tmp_path, robot):
    d, _ = _run(robot, [robot.neutral] * 5)
    path = d.save_recording(tmp_path / "rec.npz")
    with np.load(path, allow_pickle=False) as z:
        assert z["commanded"].shape == (5, 42)
    assert [p.name for p in tmp_path.iterdir()] == ["rec.npz"]
