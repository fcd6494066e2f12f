import numpy as np

from rmdb_runtime.robot.kinematics import capsule_segments, marker, marker_positions

from conftest import random_poses


def test_neutral_pose_is_a_seated_human_figure(robot):
    q = robot.neutral
    head, hl, hr = marker(robot, q, "head")[0], marker(robot, q, "hand_l")[0], marker(robot, q, "hand_r")[0]
    sl, sr = marker(robot, q, "shoulder_l")[0], marker(robot, q, "shoulder_r")[0]
    assert head[1] > sl[1] > hl[1] > 0  # y up: head over shoulders over hands resting on the lap
    assert sl[0] > 0 > sr[0]  # +x is the robot's left
    assert np.isclose(np.linalg.norm(sl - sr), 0.40, atol=0.01)  # shoulder breadth
    assert hl[2] > 0.3 and hr[2] > 0.3  # forearms forward over the thighs
    eye_l, eye_r = marker(robot, q, "eye_l")[0], marker(robot, q, "eye_r")[0]
    assert eye_l[2] > head[2] and eye_l[0] > eye_r[0]  # eyes on the face, z forward


def test_arm_lengths_are_preserved_in_any_pose(robot):
    q = random_poses(robot, 500)
    upper = np.linalg.norm(marker(robot, q, "elbow_l") - marker(robot, q, "shoulder_l"), axis=1)
    fore = np.linalg.norm(marker(robot, q, "wrist_r") - marker(robot, q, "elbow_r"), axis=1)
    assert np.allclose(upper, 0.29) and np.allclose(fore, 0.25)


def test_positive_joint_values_mean_the_same_movement_on_both_sides(robot):
    q = robot.pose({"shoulder_pitch_l": 1.5, "shoulder_pitch_r": 1.5, "elbow_l": 0, "elbow_r": 0,
                    "shoulder_roll_l": 0, "shoulder_roll_r": 0})
    hl, hr = marker(robot, q, "hand_l")[0], marker(robot, q, "hand_r")[0]
    assert hl[2] > 0.5 and hr[2] > 0.5  # pitch raises both arms forward
    assert np.isclose(hl[0], -hr[0]) and np.allclose(hl[1:], hr[1:])  # mirror images


def test_vectorised_fk_equals_pose_by_pose(robot):
    q = random_poses(robot, 50, seed=3)
    batch = marker_positions(robot, q)
    single = np.stack([marker_positions(robot, qi)[0] for qi in q])
    assert np.allclose(batch, single)
    assert capsule_segments(robot, q).shape == (50, len(robot.links), 2, 3)


def test_marker_subsets_match_fig_3_2(robot):
    names = [m[0] for m in robot.markers]
    subsets = {k: [names[i] for i in v] for k, v in robot.marker_subsets.items()}
    assert set(subsets) == {"torso", "arm_l", "arm_r"}
    assert "hand_l" in subsets["arm_l"] and "head" in subsets["torso"]
    assert [names[i] for i in robot.end_effectors] == ["head", "hand_l", "hand_r"]


def test_numba_fk_matches_numpy_fk(robot, checker):
    for q in random_poses(robot, 100, seed=5):
        assert np.allclose(checker.segments(q), capsule_segments(robot, q)[0])
