import numpy as np
import pytest

from rmdb_runtime.errors import GestureError
from rmdb_runtime.motiondb.library import GestureLibrary
from rmdb_runtime.motion.keyframes import load_keyframe_gesture

from conftest import REPO


@pytest.fixture(scope="module")
def lib(robot):
    return GestureLibrary(robot, REPO / "database" / "gestures", 30.0)


def test_shipped_gestures_load(lib):
    assert {"YES", "NO", "BOW", "BYEBYE", "SPREAD_BOTH", "GAZE"} <= set(lib.names())
    assert lib.rejected == {}


@pytest.mark.parametrize("speed", [0.5, 1.0, 2.0])
def test_every_rendering_is_within_limits_and_collision_free(robot, checker, lib, speed):
    for name in lib.names():
        spec = lib.info(name)["parameters"].get("speed")
        params = {"speed": min(max(speed, spec["min"]), spec["max"])} if spec else {}
        tr = lib.synthesize(name, params)
        full = np.tile(robot.neutral, (tr.n_frames, 1))
        full[:, tr.channels] = tr.positions
        assert np.all(full >= robot.lower) and np.all(full <= robot.upper), name
        steps = np.abs(np.diff(full, axis=0)) * 30
        assert np.all(steps <= robot.velocity_limit + 1e-9), (name, speed)
        assert not checker.collides_batch(full).any(), name


def test_parameters_change_the_motion(robot, lib):
    i = list(lib.synthesize("GAZE", {"phi": 0.8}).channels).index(robot.index("neck_yaw"))
    left = lib.synthesize("GAZE", {"phi": 0.8}).positions[-1, i]
    right = lib.synthesize("GAZE", {"phi": -0.8}).positions[-1, i]
    assert left > 0.5 and right < -0.5
    two, four = lib.synthesize("YES", {"repeats": 2}), lib.synthesize("YES", {"repeats": 4})
    assert four.n_frames > two.n_frames
    small = lib.synthesize("SPREAD_BOTH", {"amplitude": 0.5}).positions
    big = lib.synthesize("SPREAD_BOTH", {"amplitude": 1.0}).positions
    assert np.ptp(big, axis=0).max() > np.ptp(small, axis=0).max()


def test_bad_parameters_are_refused_with_the_reason(lib):
    with pytest.raises(GestureError, match="unknown parameter"):
        lib.synthesize("YES", {"bogus": 1})
    with pytest.raises(GestureError, match=r"phi=3.0 outside \[-1.0, 1.0\]"):
        lib.synthesize("GAZE", {"phi": 3.0})
    with pytest.raises(GestureError, match="not a number"):
        lib.synthesize("GAZE", {"phi": "left"})
    with pytest.raises(GestureError, match="must be an integer"):
        lib.synthesize("YES", {"repeats": 1.5})
    with pytest.raises(GestureError, match="unknown gesture 'WAVE'"):
        lib.synthesize("WAVE")


def test_a_broken_gesture_file_is_skipped_and_named(tmp_path, robot):
    (tmp_path / "GOOD.yaml").write_text((REPO / "database/gestures/NO.yaml").read_text())
    (tmp_path / "BAD.yaml").write_text("name: BAD\nchannels: [elbow_q]\nkeyframes: [{t_s: 0, pose: {}}]\n")
    (tmp_path / "UGLY.yaml").write_text("name: [unclosed\n")
    lib = GestureLibrary(robot, tmp_path, 30.0)
    assert lib.names() == ["NO"]
    assert "unknown channel 'elbow_q'" in lib.rejected["BAD.yaml"]
    assert "UGLY.yaml" in lib.rejected


def test_unquoted_yes_is_caught(tmp_path, robot):
    p = tmp_path / "YES.yaml"
    p.write_text("name: YES\nchannels: [neck_pitch]\nkeyframes: [{t_s: 0, pose: {}}]\n")
    with pytest.raises(GestureError, match="quote names"):
        load_keyframe_gesture(p, robot)


def test_all_18_gestures_of_table_3_2_exist(lib):
    table_3_2 = {"GAZE", "YES", "NO", "BOW", "SHAKE_NECK", "THINK", "FLEX_MUSCLE", "POINT_AT_MYSELF",
                 "BYEBYE", "BYEBYE_BOTH", "SWING", "SWING_BOTH", "LOOK_AT_CLOCK", "SHAKE", "SHAKE_BOTH",
                 "SPREAD_BOTH", "PUNCH", "POINT"}
    assert table_3_2 <= set(lib.names())
    assert set(lib.info("POINT")["parameters"]) >= {"x", "y", "z", "phi", "theta"}
    assert set(lib.info("SHAKE_BOTH")["parameters"]) >= {"phi", "theta", "l"}
    assert set(lib.info("FLEX_MUSCLE")["parameters"]) >= {"phi", "theta"}


def test_point_picks_the_hand_on_the_targets_side_and_aims_at_it(robot, checker, lib):
    from rmdb_runtime.robot.kinematics import marker

    for x, side in ((1.0, "l"), (-1.0, "r")):
        target = np.array([x, 0.9, 1.5])
        tr = lib.synthesize("POINT", dict(zip("xyz", target)))
        names = [robot.channels[c].name for c in tr.channels]
        assert f"shoulder_pitch_{side}" in names
        q = robot.neutral.copy()
        q[tr.channels] = tr.positions[tr.key_frames[0]]
        shoulder, hand = marker(robot, q, f"shoulder_{side}")[0], marker(robot, q, f"hand_{side}")[0]
        d, t = hand - shoulder, target - shoulder
        angle = np.degrees(np.arccos(d @ t / np.linalg.norm(d) / np.linalg.norm(t)))
        assert angle < 10.0


def test_point_and_punch_are_collision_free_over_their_parameter_range(robot, checker, lib):
    rng = np.random.default_rng(4)
    for name in ("POINT", "PUNCH"):
        spec = lib.info(name)["parameters"]
        for _ in range(40):
            p = {k: float(rng.uniform(spec[k]["min"], spec[k]["max"])) for k in "xyz"}
            tr = lib.synthesize(name, p)
            full = np.tile(robot.neutral, (tr.n_frames, 1))
            full[:, tr.channels] = tr.positions
            assert not checker.collides_batch(full).any(), (name, p)


def test_shake_both_breadth_sets_the_distance_between_the_hands(robot, lib):
    from rmdb_runtime.robot.kinematics import marker

    widths = []
    for l in (0.4, 0.8):
        tr = lib.synthesize("SHAKE_BOTH", {"l": l})
        q = robot.neutral.copy()
        q[tr.channels] = tr.positions[tr.key_frames[0]]
        widths.append(marker(robot, q, "hand_l")[0][0] - marker(robot, q, "hand_r")[0][0])
    assert widths[1] > widths[0] + 0.25
