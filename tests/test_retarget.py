"""Retargeting: a trajectory generated from the robot model itself comes back."""

import numpy as np

from rmdb_runtime.motion.mocap import MarkerSequence
from rmdb_runtime.motion.retarget import CHAINS, REQUIRED, retarget
from rmdb_runtime.robot.kinematics import marker_positions


def _robot_capture(robot, seconds=3.0, rate=30.0, seed=0):
    """Smooth random motion of every retargeted joint within its position and velocity limits
    (a motion the robot itself can make), seen as the robot's own markers."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate)) / rate
    q = np.repeat(robot.neutral[None], len(t), axis=0)
    for joints, _ in CHAINS:
        for name in joints:
            c = robot.index(name)
            lo, hi = robot.lower[c], robot.upper[c]
            f_hz = rng.uniform(0.2, 0.6)
            mid = 0.5 * (lo + hi)
            amp = min(0.3 * (hi - lo), 0.8 * robot.velocity_limit[c] / (2 * np.pi * f_hz))
            q[:, c] = mid + amp * np.sin(2 * np.pi * f_hz * t + rng.uniform(0, 6))
    names = tuple(n for n, _f, _o in robot.markers)
    seq = MarkerSequence(marker_positions(robot, q), rate, names, source="robot")
    return q, seq


def test_retargeting_reproduces_a_trajectory_generated_from_the_robot_model(robot):
    q, seq = _robot_capture(robot)
    out = retarget(seq, robot, {m: m for m in REQUIRED})
    mi = {n: k for k, (n, _f, _o) in enumerate(robot.markers)}
    got = marker_positions(robot, out.q)
    want = seq.positions_m
    for name in ("elbow_l", "wrist_l", "elbow_r", "wrist_r", "neck", "head"):
        err = np.linalg.norm(got[:, mi[name]] - want[:, mi[name]], axis=1)
        assert err.max() < 0.02, (name, err.max())
    assert out.mean_error_m < 0.01
    assert np.all(out.q >= robot.lower - 1e-12) and np.all(out.q <= robot.upper + 1e-12)
    # continuous: no frame-to-frame jump larger than the joints' velocity limits allow
    step = np.abs(np.diff(out.q, axis=0)).max(axis=0)
    assert np.all(step <= robot.velocity_limit / 30.0 + 1e-9)


def test_a_taller_subject_drives_the_robot_the_same_way(robot):
    q, seq = _robot_capture(robot, seed=1)
    tall = MarkerSequence(seq.positions_m * 1.3, seq.rate_hz, seq.marker_names, source="tall")
    a = retarget(seq, robot, {m: m for m in REQUIRED})
    b = retarget(tall, robot, {m: m for m in REQUIRED})
    arms = robot.indices([j for joints, _ in CHAINS[2:] for j in joints])
    assert np.abs(a.q[:, arms] - b.q[:, arms]).max() < 0.05


def test_cli_retargets_a_real_bow_and_renders_gestures(shared_data, tmp_path):
    import json

    import pytest

    from conftest import rmdb

    if not (shared_data / "bandai").is_dir():
        pytest.skip("no Bandai captures")
    out, gif = tmp_path / "bow.npz", tmp_path / "bow.gif"
    r = rmdb("db", "retarget", str(shared_data / "bandai/set1/dataset-1_bow_normal_001.bvh"),
             "--out", str(out), "--gif", str(gif), "--json", "-", timeout=300)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["mean_error_m"] < 0.05 and gif.read_bytes()[:6] == b"GIF89a"
    with np.load(out, allow_pickle=False) as z:
        q, channels = z["q"], list(z["channels"])
    pitch = q[:, channels.index("torso_pitch")]
    assert pitch.max() - pitch[0] > 0.3                 # the robot bows with the actor
    r = rmdb("render", "POINT", "-p", "x=0.6", "-p", "y=1.0", "-p", "z=1.2", "-o", str(tmp_path / "p.gif"), timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "p.gif").read_bytes()[:6] == b"GIF89a"


def test_a_standing_bow_retargeted_onto_the_seated_robot_lifts_its_hands_off_the_lap(robot, checker, shared_data):
    from rmdb_runtime.motion.clearance import lift_clear
    from rmdb_runtime.motion.mocap.load import load_capture
    from rmdb_runtime.motion.mocap.skeleton_map import load_skeleton_map

    seq = load_capture(shared_data / "bandai" / "set1" / "dataset-1_bow_normal_001.bvh", "bvh")
    out = retarget(seq, robot, load_skeleton_map("bandai-bvh").retarget)
    before = checker.collides_batch(out.q)
    assert before.mean() > 0.5          # the subject's hanging hands go through the thighs
    lifted, ok = lift_clear(robot, checker, out.q)
    assert ok and not checker.collides_batch(lifted).any()
    torso = robot.index("torso_pitch")
    assert np.array_equal(lifted[:, torso], out.q[:, torso])     # the bow itself is untouched
    assert np.all(lifted >= robot.lower - 1e-12) and np.all(lifted <= robot.upper + 1e-12)


def test_an_overhead_wave_stays_on_one_shoulder_branch_and_the_valves_can_follow_it(robot, checker, shared_data):
    """Bandai set 2's overhead one-hand wave: solved afresh every frame, the shoulder's IK
    flips between two solutions (jumps of ~2.8 rad a frame, the fit 0.15 m off); solved from
    the previous frame it stays on one branch and the valves can play it (issue 15)."""
    import pytest

    from rmdb_runtime.motion.mocap.load import load_capture
    from rmdb_runtime.motion.mocap.skeleton_map import load_skeleton_map
    from rmdb_runtime.motiondb.build_captured import VELOCITY_MAX_DEVIATION_RAD, Retargeter

    path = shared_data / "bandai" / "set2" / "dataset-2_wave-left-hand_normal_001.bvh"
    if not path.is_file():
        pytest.skip("no Bandai captures")
    seq = load_capture(path, "bvh")
    seq = seq.with_positions(seq.positions_m[:int(5.0 * seq.rate_hz)])
    mapping = load_skeleton_map("bandai-bvh").retarget
    arm = robot.indices(["shoulder_pitch_l", "shoulder_roll_l", "shoulder_yaw_l"])
    fresh, kept = (retarget(seq, robot, mapping, continuous=c) for c in (False, True))
    jump = {k: float(np.abs(np.diff(o.q_fit[:, arm], axis=0)).max()) for k, o in (("fresh", fresh), ("kept", kept))}
    assert jump["fresh"] > 1.0 and jump["kept"] < 1.0, jump
    assert fresh.mean_error_m > 0.1 and kept.mean_error_m < 0.07
    err, stray, _q, _stretch = Retargeter(robot, checker, 2.0)(seq)
    assert err == pytest.approx(kept.mean_error_m) and stray <= VELOCITY_MAX_DEVIATION_RAD
