"""Gestures synthesised from the shipped motion database (thesis 3.4.3) in the library."""

import numpy as np
import pytest

from rmdb_runtime.config import load_config
from rmdb_runtime.motiondb.library import GestureLibrary, library_from_config
from rmdb_runtime.motiondb.gesture import DatabaseGesture, SynthesisOptions
from rmdb_runtime.robot.kinematics import marker

from conftest import REPO, write_config

GESTURES = REPO / "database" / "gestures"
DB = REPO / "database" / "motion"


@pytest.fixture(scope="module")
def lib(robot):
    return GestureLibrary(robot, GESTURES, 30.0, DB)


def _hand_at_key(robot, traj, side):
    q = robot.neutral[None].copy()
    q[0, traj.channels] = traj.positions[traj.key_frames[0]]
    return marker(robot, q, f"hand_{side}")[0]


def test_every_shipped_gesture_plays_from_the_database_within_the_limits(robot, lib):
    assert lib.rejected == {}
    for name in lib.names():
        assert isinstance(lib.gestures[name], DatabaseGesture), name
        tr = lib.synthesize(name)
        assert lib.info(name)["source"].startswith("motion database")
        lo, hi = robot.lower[tr.channels], robot.upper[tr.channels]
        assert np.all(tr.positions >= lo - 1e-9) and np.all(tr.positions <= hi + 1e-9), name
        if tr.n_frames > 1:
            v = np.abs(np.diff(tr.positions, axis=0)).max(axis=0) * tr.rate_hz
            assert np.all(v <= robot.velocity_limit[tr.channels] * 1.05), name


def test_pointing_picks_the_hand_on_the_targets_side_and_reaches_the_target(robot, lib):
    left = lib.synthesize("POINT", {"x": 0.3, "y": 0.4, "z": 0.5})
    right = lib.synthesize("POINT", {"x": -0.3, "y": 0.4, "z": 0.5})
    assert left.params["side"] == 1.0 and right.params["side"] == -1.0
    names_l = {robot.channels[c].name for c in left.channels}
    names_r = {robot.channels[c].name for c in right.channels}
    assert "shoulder_pitch_l" in names_l and "shoulder_pitch_r" in names_r and "shoulder_pitch_l" not in names_r
    # with the default key-pose correction the hand is on the target, on either side
    assert np.linalg.norm(_hand_at_key(robot, left, "l") - [0.3, 0.4, 0.5]) < 0.01
    assert np.linalg.norm(_hand_at_key(robot, right, "r") - [-0.3, 0.4, 0.5]) < 0.01
    # a far target: the hand goes out along the shoulder->target ray
    far = lib.synthesize("POINT", {"x": 1.0, "y": 1.2, "z": 2.0})
    shoulder = marker(robot, robot.neutral[None], "shoulder_l")[0]
    d_hand = _hand_at_key(robot, far, "l") - shoulder
    d_target = np.array([1.0, 1.2, 2.0]) - shoulder
    cos = d_hand @ d_target / np.linalg.norm(d_hand) / np.linalg.norm(d_target)
    assert cos > 0.99


def test_without_correction_the_blend_alone_lands_near_the_target(robot):
    plain = GestureLibrary(robot, GESTURES, 30.0, DB, SynthesisOptions(correction=frozenset()))
    corrected = GestureLibrary(robot, GESTURES, 30.0, DB)
    targets = [(0.0, 0.5, 0.4), (0.25, 0.65, 0.35), (0.35, 0.35, 0.4)]
    e_plain = [np.linalg.norm(_hand_at_key(robot, plain.synthesize("POINT", dict(zip("xyz", t))), "l") - t)
               for t in targets]
    e_corr = [np.linalg.norm(_hand_at_key(robot, corrected.synthesize("POINT", dict(zip("xyz", t))), "l") - t)
              for t in targets]
    # captured examples (issue 15) cover the area more thinly than the authored grid did: the
    # blend alone is within 0.2 m (0.165 m at x = 0, where the corrected fills self-collide)
    assert max(e_plain) < 0.2 and max(e_corr) < 0.01 and min(e_plain) > max(e_corr)


def test_synthesis_at_an_examples_own_hand_position_reproduces_that_example(robot):
    lib = GestureLibrary(robot, GESTURES, 30.0, DB, SynthesisOptions(correction=frozenset(), c_steps2=1e-3))
    g = lib.gestures["POINT"]
    k = 4
    x, y, z = g.entry.params[k, :3]
    # side=1: the stored left hand, even where the example reaches across to x < 0
    frames = g.blend(robot, g.resolve_params({"x": float(x), "y": float(y), "z": float(z), "side": 1.0}))
    assert np.abs(frames - g.entry.frames[k]).max() < 1e-6


def test_repeats_retile_the_cycle_and_speed_rescales_time(robot, lib):
    for k in (1, 2, 4, 6):
        db = lib.synthesize("SHAKE", {"repeats": k})
        kf = lib.render_keyframes("SHAKE", {"repeats": k})
        assert abs(db.n_frames - kf.n_frames) <= 1, k
    slow = lib.synthesize("YES", {"speed": 0.5})
    normal = lib.synthesize("YES")
    assert slow.duration_s == pytest.approx(2 * normal.duration_s, abs=0.05)


def test_a_corrupt_database_file_is_reported_and_that_gesture_falls_back_to_keyframes(robot, tmp_path):
    import shutil

    shutil.copytree(DB, tmp_path / "motion")
    (tmp_path / "motion" / "NO.npz").write_bytes(b"not a zip file")
    lib = GestureLibrary(robot, GESTURES, 30.0, tmp_path / "motion")
    assert "NO.npz" in lib.rejected and str(tmp_path / "motion" / "NO.npz") in lib.rejected["NO.npz"]
    assert not isinstance(lib.gestures["NO"], DatabaseGesture)
    assert lib.synthesize("NO").n_frames > 1
    assert isinstance(lib.gestures["YES"], DatabaseGesture)


def test_config_selects_the_database_or_keyframes_only(robot, tmp_path):
    on = library_from_config(load_config(write_config(tmp_path)), robot)
    off = library_from_config(load_config(write_config(tmp_path, **{"gestures.database": None})), robot)
    assert isinstance(on.gestures["BOW"], DatabaseGesture)
    assert not isinstance(off.gestures["BOW"], DatabaseGesture)


def test_the_daemon_points_from_the_database_and_the_mock_hand_arrives(daemon, robot):

    from conftest import rmdb

    cfg, proc, tmp = daemon
    c = ["--config", str(cfg)]
    listing = rmdb(*c, "gesture", "--list", "--json")
    assert listing.returncode == 0, listing.stderr
    r = rmdb(*c, "gesture", "POINT", "--param", "x=0.3", "--param", "y=0.4", "--param", "z=0.5", "--wait")
    assert r.returncode == 0, r.stderr
    rmdb(*c, "stop")
    proc.terminate()
    proc.wait(30)
    rec = np.load(tmp / "record.npz")
    q = rec["measured"]          # the simulated pneumatic robot's own joint angles
    hands = marker(robot, q, "hand_l")
    # the mock robot's hand, lagging the setpoints, still comes within 2 cm of the target
    assert np.linalg.norm(hands - [0.3, 0.4, 0.5], axis=1).min() < 0.02
    assert "motion database" in listing.stdout


def test_a_parameterless_captured_gesture_plays_its_most_typical_example_unflattened(robot, lib):
    g = lib.gestures["BYEBYE_BOTH"]
    e = g.entry
    tr = lib.synthesize("BYEBYE_BOTH")
    flat = e.frames.reshape(e.n_examples, -1)
    typical = int(np.argmin(((flat[:, None] - flat[None]) ** 2).sum(axis=(1, 2))))
    # played as captured up to where `repeats` (3 of its waves) cuts to the last wave's end,
    # less the half wave before that seam over which the join is spread
    bounds = g._cycle_bounds
    kept = bounds[tr.params["repeats"]] - int(np.min(np.diff(bounds))) // 2
    assert np.allclose(tr.positions[:kept], e.frames[typical][:kept])
    after_seam = (len(e.frames[typical]) - bounds[-1]) // 2       # the last wave's end, past the spread
    assert np.allclose(tr.positions[-after_seam:], e.frames[typical][-after_seam:])
    # the mean of the aligned waves would have lost part of their swing; the played one keeps it
    assert np.ptp(tr.positions, axis=0).sum() > np.ptp(e.frames.mean(axis=0), axis=0).sum()


def test_a_self_colliding_database_synthesis_is_replaced_by_the_keyframes_or_refused(robot, tmp_path, caplog):
    import yaml

    from rmdb_runtime.errors import GestureError
    from rmdb_runtime.motion.trajectory import Trajectory
    from rmdb_runtime.robot.collision import SelfCollisionChecker

    lib = GestureLibrary(robot, GESTURES, 30.0, DB, checker=SelfCollisionChecker(robot))
    doc = yaml.safe_load((REPO / "database" / "robot.yaml").read_text())
    crossed = robot.pose(doc["collision_poses"]["forearms_crossed"])
    g = lib.gestures["SHAKE_BOTH"]
    colliding = Trajectory("SHAKE_BOTH", np.arange(len(crossed)), np.repeat(crossed[None], 5, axis=0), 30.0)
    g.render = lambda robot, rate_hz, params=None: colliding
    traj = lib.synthesize("SHAKE_BOTH")
    assert traj.n_frames > 5 and "playing the keyframes" in caplog.text and lib.fallbacks == 1
    lib.keyframes["SHAKE_BOTH"].render = lambda robot, rate_hz, params=None: colliding
    with pytest.raises(GestureError, match="self-collides at frame 0"):
        lib.synthesize("SHAKE_BOTH")


def test_pointing_with_a_face_direction_turns_the_head_there_on_either_side(robot, lib):
    from rmdb_runtime.motion.gaze import gaze_direction

    for p in ({"x": 0.3, "y": 0.4, "z": 0.5, "phi": -0.2, "theta": -0.3},
              {"x": -0.3, "y": 0.4, "z": 0.5, "phi": -0.5, "theta": 0.2}):
        tr = lib.synthesize("POINT", p)
        q = robot.neutral[None].copy()
        q[0, tr.channels] = tr.positions[tr.key_frames[0]]
        face = gaze_direction(robot, q)[0]
        assert np.abs(face - [p["phi"], p["theta"]]).max() < 0.15, (p, face)
