"""Self-collision of the physical model: capsules per link (thesis 3.2, 3.5.4).

Two implementations of one question, "does any non-adjacent pair of capsules overlap?":
- `fast`: a numba kernel on segment-segment distances (nogil, so planners can run it in
  threads while the event loop ticks);
- `fcl`: python-fcl capsule collision, the reference the fast path is tested against.
Pairs listed in the description's `allowed_pairs` (adjacent links) are never checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .description import RobotDescription
from .kinematics import capsule_segments, frame_transforms


@numba.njit(cache=True, nogil=True)
def _segment_distance(p1, q1, p2, q2):
    """Distance between segments p1-q1 and p2-q2 (Ericson, Real-Time Collision Detection 5.1.9)."""
    eps = 1e-12
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = d1 @ d1
    e = d2 @ d2
    f = d2 @ r
    if a <= eps and e <= eps:
        s = 0.0
        t = 0.0
    elif a <= eps:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1 @ r
        if e <= eps:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1 @ d2
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > eps else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    diff = (p1 + d1 * s) - (p2 + d2 * t)
    return math.sqrt(diff @ diff)


@numba.njit(cache=True, nogil=True)
def pair_clearances(segments, radii, pairs):
    """Surface distance (m, negative when overlapping) of each checked pair -> (P,)."""
    out = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        out[k] = _segment_distance(segments[i, 0], segments[i, 1],
                                   segments[j, 0], segments[j, 1]) - radii[i] - radii[j]
    return out


@numba.njit(cache=True, nogil=True)
def first_collision(segments, radii, pairs):
    """Index of the first overlapping pair of one pose's capsules, or -1."""
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        d = _segment_distance(segments[i, 0], segments[i, 1], segments[j, 0], segments[j, 1])
        if d < radii[i] + radii[j]:
            return k
    return -1


@numba.njit(cache=True, nogil=True)
def batch_collides(segments, radii, pairs):
    """(N, L, 2, 3) capsule segments -> (N,) bool."""
    n = segments.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for p in range(n):
        out[p] = first_collision(segments[p], radii, pairs) >= 0
    return out


def _rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +z onto `direction` (unit)."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, direction)
    c = float(z @ direction)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k * (1.0 / (1.0 + c))


@dataclass
class Contact:
    link_a: str
    link_b: str
    clearance_m: float


class SelfCollisionChecker:
    """Checks poses and straight joint-space segments for self-collision."""

    def __init__(self, robot: RobotDescription):
        self.robot = robot
        names = [c.name for c in robot.links]
        pairs = [(i, j) for i in range(len(names)) for j in range(i + 1, len(names))
                 if frozenset((names[i], names[j])) not in robot.allowed_pairs]
        self.pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        self.radii = np.array([c.radius_m for c in robot.links])
        self.link_names = names
        self._reach_m = self._joint_reach()
        self._fcl = None

    # ---- fast path ---------------------------------------------------------------------------
    def warm_up(self) -> None:
        """Compile the numba kernels (cached on disk) before anything time-critical runs."""
        self.collides(self.robot.neutral)
        self.collides_batch(self.robot.neutral[None])

    def collides(self, q: np.ndarray) -> bool:
        seg = capsule_segments(self.robot, q)[0]
        return first_collision(seg, self.radii, self.pairs) >= 0

    def collides_batch(self, q: np.ndarray) -> np.ndarray:
        return batch_collides(capsule_segments(self.robot, q), self.radii, self.pairs)

    def clearances(self, q: np.ndarray) -> np.ndarray:
        """(P,) surface distance of each checked pair for one pose."""
        return pair_clearances(capsule_segments(self.robot, q)[0], self.radii, self.pairs)

    def contacts(self, q: np.ndarray) -> list[Contact]:
        """Every overlapping pair of one pose, with its (negative) clearance."""
        clear = self.clearances(q)
        return [Contact(self.link_names[i], self.link_names[j], float(clear[k]))
                for k, (i, j) in enumerate(self.pairs) if clear[k] < 0]

    # ---- straight joint-space segments -----------------------------------------------------
    def _joint_reach(self) -> np.ndarray:
        """Per channel: an upper bound (m) on how far any capsule surface point moves per radian.

        A rotation by dtheta moves a point at distance r from the joint by at most r*dtheta; r is
        bounded by the chain of frame offsets from the joint to the link plus the link extent.
        """
        frames = self.robot.frames
        reach = np.zeros(self.robot.n_channels)
        for link in self.robot.links:
            extent = max(np.linalg.norm(link.a_m), np.linalg.norm(link.b_m)) + link.radius_m
            chain, f = 0.0, link.frame
            while f >= 0:
                if frames[f].channel >= 0:
                    reach[frames[f].channel] = max(reach[frames[f].channel], chain + extent)
                chain += float(np.linalg.norm(frames[f].origin_m))
                f = frames[f].parent
        return reach

    def segment_steps(self, q0: np.ndarray, q1: np.ndarray, tolerance_m: float) -> int:
        """Samples needed so no surface point moves more than tolerance_m between samples."""
        bound = float(np.abs(np.asarray(q1) - np.asarray(q0)) @ self._reach_m)
        return max(1, int(math.ceil(bound / tolerance_m)))

    def segment_collides(self, q0, q1, tolerance_m: float = 0.01) -> float | None:
        """First colliding fraction s in [0, 1] along q0->q1, or None when the segment is free."""
        n = self.segment_steps(q0, q1, tolerance_m)
        s = np.linspace(0.0, 1.0, n + 1)
        poses = np.asarray(q0)[None] + s[:, None] * (np.asarray(q1) - np.asarray(q0))[None]
        hits = self.collides_batch(poses)
        return float(s[np.argmax(hits)]) if hits.any() else None

    # ---- FCL reference -----------------------------------------------------------------------
    def _fcl_objects(self):
        import fcl  # imported lazily: the fast path must not need it at run time

        if self._fcl is None:
            objs = []
            for link in self.robot.links:
                length = float(np.linalg.norm(link.b_m - link.a_m))
                geom = fcl.Capsule(link.radius_m, length) if length > 1e-9 else fcl.Sphere(link.radius_m)
                objs.append(fcl.CollisionObject(geom, fcl.Transform()))
            self._fcl = (fcl, objs)
        return self._fcl

    def fcl_contacts(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Overlapping pairs by python-fcl (the reference implementation)."""
        fcl, objs = self._fcl_objects()
        seg = capsule_segments(self.robot, q)[0]
        for obj, (a, b) in zip(objs, seg):
            d = b - a
            length = np.linalg.norm(d)
            rot = _rotation_z_to(d / length) if length > 1e-9 else np.eye(3)
            obj.setTransform(fcl.Transform(rot, (a + b) / 2.0))
        hits = []
        request = fcl.CollisionRequest()
        for i, j in self.pairs:
            result = fcl.CollisionResult()
            if fcl.collide(objs[i], objs[j], request, result):
                hits.append((self.link_names[i], self.link_names[j]))
        return hits

    def fcl_collides(self, q: np.ndarray) -> bool:
        return bool(self.fcl_contacts(q))


__all__ = ["SelfCollisionChecker", "Contact", "frame_transforms"]
