"""Forward kinematics of the physical model, vectorised over many poses (numpy).

Poses are full 42-channel frames; only the 26 model joints move frames. Results are in the
robot frame of DESIGN.md (x left, y up, z forward, metres, origin at the pelvis).
"""

from __future__ import annotations

import numpy as np

from .description import RobotDescription


def _axis_rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues' formula for one unit axis and N angles -> (N, 3, 3)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s = np.sin(angle)[:, None, None]
    c = np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def frame_transforms(robot: RobotDescription, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotation (N, F, 3, 3) and position (N, F, 3) of every model frame."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = q.shape[0]
    n_frames = len(robot.frames)
    rot = np.empty((n, n_frames, 3, 3))
    pos = np.empty((n, n_frames, 3))
    for i, fr in enumerate(robot.frames):
        if fr.parent < 0:
            r_parent = np.broadcast_to(np.eye(3), (n, 3, 3))
            p_parent = np.zeros((n, 3))
        else:
            r_parent = rot[:, fr.parent]
            p_parent = pos[:, fr.parent]
        pos[:, i] = p_parent + r_parent @ fr.origin_m
        if fr.axis is None:
            rot[:, i] = r_parent
        else:
            rot[:, i] = r_parent @ _axis_rotations(fr.axis, q[:, fr.channel])
    return rot, pos


def _points(rot, pos, frames, offsets) -> np.ndarray:
    """Points given by (frame index, local offset) pairs -> (N, P, 3)."""
    r = rot[:, frames]  # (N, P, 3, 3)
    return pos[:, frames] + np.einsum("npij,pj->npi", r, offsets)


def marker_positions(robot: RobotDescription, q: np.ndarray) -> np.ndarray:
    """The mocap-like marker set (Fig. 3.2) -> (N, M, 3); names in robot.markers order."""
    rot, pos = frame_transforms(robot, q)
    frames = np.array([m[1] for m in robot.markers])
    offsets = np.array([m[2] for m in robot.markers])
    return _points(rot, pos, frames, offsets)


def capsule_segments(robot: RobotDescription, q: np.ndarray) -> np.ndarray:
    """End points of every link capsule -> (N, L, 2, 3)."""
    rot, pos = frame_transforms(robot, q)
    frames = np.array([c.frame for c in robot.links])
    a = _points(rot, pos, frames, np.array([c.a_m for c in robot.links]))
    b = _points(rot, pos, frames, np.array([c.b_m for c in robot.links]))
    return np.stack([a, b], axis=2)


def marker(robot: RobotDescription, q: np.ndarray, name: str) -> np.ndarray:
    """One named marker (head, eye_l, elbow_r, wrist_l, hand_r, ...) -> (N, 3)."""
    names = [m[0] for m in robot.markers]
    return marker_positions(robot, q)[:, names.index(name)]
