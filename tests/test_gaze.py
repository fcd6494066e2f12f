"""Appendix B: sharing rate, head angle and eye convergence."""

import numpy as np
import pytest

from rmdb_runtime.motion.gaze import EyeGeometry, gaze_angles, sharing_rate
from rmdb_runtime.robot.kinematics import marker


def test_sharing_rate_follows_eq_b1():
    assert sharing_rate(np.pi / 24) == 1.0
    assert sharing_rate(-np.pi / 12) == 1.0
    assert sharing_rate(np.pi / 8) == pytest.approx(0.5)
    assert sharing_rate(np.pi / 6) == pytest.approx(0.0)
    assert sharing_rate(np.pi / 3) == 0.0


def _target(eyes, v_rad, distance_m=1.5):
    return eyes.pivot_m + np.array([distance_m * np.sin(v_rad), eyes.eye_height_m, distance_m * np.cos(v_rad)])


@pytest.mark.parametrize("v", [-np.pi / 3, -np.pi / 6, np.pi / 6, np.pi / 3])
def test_appendix_cases_the_head_turns_fully_beyond_pi_6(robot, v):
    eyes = EyeGeometry.from_description(robot)
    g = gaze_angles(_target(eyes, v), eyes, alpha=0.5)
    assert g.gaze_yaw == pytest.approx(v, abs=1e-9)
    assert g.head_yaw == pytest.approx(v, abs=1e-9)             # D = 0: H = V
    # the eyes only converge: each turns inward by a few degrees
    assert abs(g.eye_yaw_l) < np.radians(3) and abs(g.eye_yaw_r) < np.radians(3)
    assert g.eye_yaw_l < 0 < g.eye_yaw_r                        # left eye looks right, right eye left
    mirrored = gaze_angles(_target(eyes, -v), eyes, alpha=0.5)
    assert mirrored.head_yaw == pytest.approx(-g.head_yaw)
    assert mirrored.eye_yaw_l == pytest.approx(-g.eye_yaw_r)


def test_within_pi_12_the_eyes_carry_the_whole_gaze(robot):
    eyes = EyeGeometry.from_description(robot)
    for v in np.linspace(-np.pi / 12, np.pi / 12, 7):
        g = gaze_angles(_target(eyes, v, distance_m=50.0), eyes, alpha=1.0)
        assert g.head_yaw == pytest.approx(0.0, abs=1e-12)
        assert 0.5 * (g.eye_yaw_l + g.eye_yaw_r) == pytest.approx(v, abs=2e-3)
        half = gaze_angles(_target(eyes, v), eyes, alpha=0.5)
        assert half.head_yaw == pytest.approx(0.5 * v, abs=1e-9)   # alpha = 0.5 shares it


def test_both_lines_of_sight_pass_through_the_target_on_the_robot_model(robot):
    """Turn the model's neck by H (forward kinematics), aim each eye by H + E: both rays hit."""
    eyes = EyeGeometry.from_description(robot)
    for v in (-0.9, -0.35, 0.2, 0.6):
        target = _target(eyes, v, distance_m=0.9)
        g = gaze_angles(target, eyes)
        q = robot.pose({"neck_yaw": g.head_yaw})[None]
        for name, e in (("eye_l", g.eye_yaw_l), ("eye_r", g.eye_yaw_r)):
            eye = marker(robot, q, name)[0]
            d = np.array([np.sin(g.head_yaw + e), np.cos(g.head_yaw + e)])
            to_target = np.array([target[0] - eye[0], target[2] - eye[2]])
            miss_m = abs(d[0] * to_target[1] - d[1] * to_target[0])
            assert miss_m < 1e-3


def test_vertical_gaze_is_shared_the_same_way(robot):
    eyes = EyeGeometry.from_description(robot)
    up = eyes.pivot_m + np.array([0.0, eyes.eye_height_m + 1.5 * np.tan(np.pi / 3), 1.5 + eyes.eye_forward_m])
    g = gaze_angles(up, eyes)
    assert g.gaze_pitch == pytest.approx(np.pi / 3, abs=1e-6)
    assert g.head_pitch == pytest.approx(np.pi / 3, abs=1e-6) and g.eye_pitch == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match="alpha"):
        gaze_angles(up, eyes, alpha=1.5)
