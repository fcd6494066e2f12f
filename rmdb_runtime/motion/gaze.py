"""Gaze movement planning of appendix B (after Masuko et al.): how a gaze toward a point is
shared between the head and the eyes, with eye convergence.

This is also the one place that turns "toward a point" into angles (`direction_angles`,
`angles_toward`, `gaze_direction`): the rules, the performer, the database build and the
precision bench all call it.

Angles here are in the robot frame's sense: yaw positive toward +x (the robot's left), pitch
positive upward. (The thesis' figure measures x the other way, which is why its eq. B.4-B.5
read x +- l/2 where we read x -+ l/2: the left eye sits at +l/2 here.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SHARING_FULL_RAD = np.pi / 12    # eq. B.1: below this the eyes carry the gaze alone
SHARING_NONE_RAD = np.pi / 6     # above this the head carries it


def sharing_rate(v_rad):
    """D = E / V of eq. B.1 for gaze angle V."""
    v = np.abs(np.asarray(v_rad, dtype=np.float64))
    ramp = (SHARING_NONE_RAD - v) / (SHARING_NONE_RAD - SHARING_FULL_RAD)
    return np.where(v <= SHARING_FULL_RAD, 1.0, np.where(v <= SHARING_NONE_RAD, ramp, 0.0))


@dataclass(frozen=True)
class EyeGeometry:
    pivot_m: np.ndarray          # the head's yaw/pitch centre, robot frame
    interocular_m: float         # l of eq. B.4-B.5
    eye_forward_m: float         # d: eyes in front of the pivot
    eye_height_m: float          # eyes above the pivot

    @classmethod
    def from_description(cls, robot) -> "EyeGeometry":
        """From the description's neck frame and eye markers at the neutral pose."""
        from ..robot.kinematics import frame_transforms, marker

        q = robot.neutral[None]
        _rot, pos = frame_transforms(robot, q)
        names = [f.name for f in robot.frames]
        pivot = pos[0, names.index("neck_yaw")]
        el, er = marker(robot, q, "eye_l")[0], marker(robot, q, "eye_r")[0]
        mid = 0.5 * (el + er)
        return cls(pivot, float(np.linalg.norm(el - er)), float(mid[2] - pivot[2]), float(mid[1] - pivot[1]))

    @property
    def centre_m(self) -> np.ndarray:
        """The point between the eyes (robot frame, metres)."""
        return self.pivot_m + np.array([0.0, self.eye_height_m, self.eye_forward_m])


@dataclass(frozen=True)
class GazeAngles:
    gaze_yaw: float       # V_x (eq. B.2)
    head_yaw: float       # H_x (eq. B.3)
    eye_yaw_l: float      # E_xl (eq. B.4), relative to the head
    eye_yaw_r: float      # E_xr (eq. B.5)
    gaze_pitch: float     # V_y, likewise vertically
    head_pitch: float     # H_y
    eye_pitch: float      # E_y (both eyes: no vertical convergence)


def gaze_angles(target_m, eyes: EyeGeometry, alpha: float = 0.5) -> GazeAngles:
    """Head and eye angles that look at `target_m` (robot frame, metres); alpha of eq. B.3."""
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must be within [0, 1], got {alpha}")
    rel = np.asarray(target_m, dtype=np.float64) - eyes.pivot_m
    v_x = float(np.arctan2(rel[0], rel[2]))                                    # eq. B.2
    h_x = float((1.0 - alpha * sharing_rate(v_x)) * v_x)                      # eq. B.3
    c, s = np.cos(h_x), np.sin(h_x)
    x_hat, z_hat = c * rel[0] - s * rel[2], s * rel[0] + c * rel[2]           # target in head coordinates
    half = 0.5 * eyes.interocular_m
    e_l = float(np.arctan2(x_hat - half, z_hat - eyes.eye_forward_m))         # eq. B.4
    e_r = float(np.arctan2(x_hat + half, z_hat - eyes.eye_forward_m))         # eq. B.5
    dy = rel[1] - eyes.eye_height_m
    v_y = float(np.arctan2(dy, z_hat - eyes.eye_forward_m))
    h_y = float((1.0 - alpha * sharing_rate(v_y)) * v_y)
    return GazeAngles(v_x, h_x, e_l, e_r, v_y, h_y, v_y - h_y)


def direction_angles(d):
    """(..., 3) directions -> (..., 2) (phi, theta): yaw toward +x (the robot's left) and pitch
    up, the angles a GAZE takes (Table 3.2 #1)."""
    d = np.asarray(d, dtype=np.float64)
    return np.stack([np.arctan2(d[..., 0], d[..., 2]), np.arctan2(d[..., 1], np.hypot(d[..., 0], d[..., 2]))],
                    axis=-1)


def angles_toward(target_m, from_m) -> tuple[float, float]:
    """(phi, theta) from the point `from_m` toward `target_m` (robot frame, metres)."""
    phi, theta = direction_angles(np.asarray(target_m, dtype=np.float64) - np.asarray(from_m, dtype=np.float64))
    return float(phi), float(theta)


def eye_centre_m(robot) -> np.ndarray:
    """The point between the eyes at the neutral pose (robot frame, metres)."""
    return eyes_of(robot).centre_m


def gaze_direction(robot, q: np.ndarray) -> np.ndarray:
    """(N, 42) poses -> (N, 2) measured (phi, theta): the head frame's rotation (FK) applied
    to the eyes' mean yaw and their pitch: where a pose looks."""
    from ..robot.kinematics import frame_transforms

    rot, _ = frame_transforms(robot, q)
    head = [f.name for f in robot.frames].index("head")
    yaw = 0.5 * (q[:, robot.index("eye_yaw_l")] + q[:, robot.index("eye_yaw_r")])
    pitch = q[:, robot.index("eye_pitch")]
    d_head = np.stack([np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)], axis=1)
    return direction_angles(np.einsum("nij,nj->ni", rot[:, head], d_head))


GAZE_DISTANCE_M = 1.5    # where a (phi, theta) gaze converges when no point is given


def direction_target(eyes: EyeGeometry, phi_rad: float, theta_rad: float,
                     distance_m: float = GAZE_DISTANCE_M) -> np.ndarray:
    """A point `distance_m` from the eyes in direction (phi yaw left-positive, theta pitch
    up-positive): how a GAZE given as angles (Table 3.2 #1) gets a convergence distance."""
    return eyes.centre_m + distance_m * np.array([np.sin(phi_rad) * np.cos(theta_rad), np.sin(theta_rad),
                                      np.cos(phi_rad) * np.cos(theta_rad)])


_EYES_CACHE: dict = {}


def eyes_of(robot) -> EyeGeometry:
    key = id(robot)
    if key not in _EYES_CACHE:
        _EYES_CACHE[key] = EyeGeometry.from_description(robot)
    return _EYES_CACHE[key]


def gaze_channel_values(robot, g: GazeAngles) -> dict[str, float]:
    """Appendix-B angles -> channel values (neck_pitch is positive downward on the robot),
    each clipped to the channel's limits."""
    values = {"neck_yaw": g.head_yaw, "neck_pitch": -g.head_pitch, "eye_yaw_l": g.eye_yaw_l,
              "eye_yaw_r": g.eye_yaw_r, "eye_pitch": g.eye_pitch}
    out = {}
    for name, v in values.items():
        ch = robot.channels[robot.index(name)]
        out[name] = float(min(max(v, ch.lower), ch.upper))
    return out
