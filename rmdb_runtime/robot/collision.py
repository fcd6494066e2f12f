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


@numba.njit(cache=True, nogil=True, inline="always")
def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@numba.njit(cache=True, nogil=True)
def _seg_dist(seg, i, j):
    """Distance between capsule axes i and j of seg (L, 2, 3), scalar arithmetic only
    (Ericson, Real-Time Collision Detection 5.1.9)."""
    eps = 1e-12
    p1x, p1y, p1z = seg[i, 0, 0], seg[i, 0, 1], seg[i, 0, 2]
    p2x, p2y, p2z = seg[j, 0, 0], seg[j, 0, 1], seg[j, 0, 2]
    d1x, d1y, d1z = seg[i, 1, 0] - p1x, seg[i, 1, 1] - p1y, seg[i, 1, 2] - p1z
    d2x, d2y, d2z = seg[j, 1, 0] - p2x, seg[j, 1, 1] - p2y, seg[j, 1, 2] - p2z
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = _dot(d1x, d1y, d1z, d1x, d1y, d1z)
    e = _dot(d2x, d2y, d2z, d2x, d2y, d2z)
    f = _dot(d2x, d2y, d2z, rx, ry, rz)
    if a <= eps and e <= eps:
        s = 0.0
        t = 0.0
    elif a <= eps:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = _dot(d1x, d1y, d1z, rx, ry, rz)
        if e <= eps:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = _dot(d1x, d1y, d1z, d2x, d2y, d2z)
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > eps else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@numba.njit(cache=True, nogil=True)
def pair_clearances(segments, radii, pairs):
    """Surface distance (m, negative when overlapping) of each checked pair -> (P,)."""
    out = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        out[k] = _seg_dist(segments, i, j) - radii[i] - radii[j]
    return out


@numba.njit(cache=True, nogil=True)
def first_collision(segments, radii, pairs):
    """Index of the first overlapping pair of one pose's capsules, or -1.

    Broad phase first: each capsule lies in the sphere around its segment's midpoint of radius
    half-length + radius; pairs whose spheres are apart cannot touch, and most pairs are.
    """
    n = segments.shape[0]
    mid = np.empty((n, 3))
    bound = np.empty(n)
    for i in range(n):
        hx = 0.5 * (segments[i, 1, 0] - segments[i, 0, 0])
        hy = 0.5 * (segments[i, 1, 1] - segments[i, 0, 1])
        hz = 0.5 * (segments[i, 1, 2] - segments[i, 0, 2])
        mid[i, 0] = segments[i, 0, 0] + hx
        mid[i, 1] = segments[i, 0, 1] + hy
        mid[i, 2] = segments[i, 0, 2] + hz
        bound[i] = math.sqrt(hx * hx + hy * hy + hz * hz) + radii[i]
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        dx = mid[i, 0] - mid[j, 0]
        dy = mid[i, 1] - mid[j, 1]
        dz = mid[i, 2] - mid[j, 2]
        reach = bound[i] + bound[j]
        if dx * dx + dy * dy + dz * dz >= reach * reach:
            continue
        if _seg_dist(segments, i, j) < radii[i] + radii[j]:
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


@numba.njit(cache=True, nogil=True)
def fk_segments_into(q, parent, origin, axis, channel, link_frame, link_a, link_b, rot, pos, r, out):
    """fk_segments writing into caller-owned buffers (rot (F,3,3), pos (F,3), r (3,3),
    out (L,2,3)): planners call it millions of times and must not allocate."""
    n_frames = parent.shape[0]
    for f in range(n_frames):
        pf = parent[f]
        for a in range(3):
            acc = 0.0 if pf < 0 else pos[pf, a]
            for b in range(3):
                if pf < 0:
                    acc += (1.0 if a == b else 0.0) * origin[f, b]
                else:
                    acc += rot[pf, a, b] * origin[f, b]
            pos[f, a] = acc
        if channel[f] < 0:
            r[:, :] = 0.0
            r[0, 0] = r[1, 1] = r[2, 2] = 1.0
        else:
            x, y, z = axis[f, 0], axis[f, 1], axis[f, 2]
            th = q[channel[f]]
            c, s_ = math.cos(th), math.sin(th)
            t = 1.0 - c
            r[0, 0] = t * x * x + c
            r[0, 1] = t * x * y - s_ * z
            r[0, 2] = t * x * z + s_ * y
            r[1, 0] = t * x * y + s_ * z
            r[1, 1] = t * y * y + c
            r[1, 2] = t * y * z - s_ * x
            r[2, 0] = t * x * z - s_ * y
            r[2, 1] = t * y * z + s_ * x
            r[2, 2] = t * z * z + c
        for a in range(3):
            for b in range(3):
                if pf < 0:
                    rot[f, a, b] = r[a, b]
                else:
                    rot[f, a, b] = (rot[pf, a, 0] * r[0, b] + rot[pf, a, 1] * r[1, b]
                                    + rot[pf, a, 2] * r[2, b])
    for i in range(link_frame.shape[0]):
        f = link_frame[i]
        for a in range(3):
            out[i, 0, a] = pos[f, a] + (rot[f, a, 0] * link_a[i, 0] + rot[f, a, 1] * link_a[i, 1]
                                        + rot[f, a, 2] * link_a[i, 2])
            out[i, 1, a] = pos[f, a] + (rot[f, a, 0] * link_b[i, 0] + rot[f, a, 1] * link_b[i, 1]
                                        + rot[f, a, 2] * link_b[i, 2])
    return out


@numba.njit(cache=True, nogil=True)
def fk_segments(q, parent, origin, axis, channel, link_frame, link_a, link_b):
    """Capsule end points (L, 2, 3) of one 42-channel pose: the numba twin of
    kinematics.capsule_segments (explicit 3x3 loops: no BLAS calls, no temporaries)."""
    n_frames = parent.shape[0]
    out = np.empty((link_frame.shape[0], 2, 3))
    return fk_segments_into(q, parent, origin, axis, channel, link_frame, link_a, link_b,
                            np.empty((n_frames, 3, 3)), np.empty((n_frames, 3)), np.empty((3, 3)), out)


@numba.njit(cache=True, nogil=True)
def poses_collide(qs, parent, origin, axis, channel, link_frame, link_a, link_b, radii, pairs):
    """(N, 42) poses -> (N,) bool, forward kinematics and capsule tests in one kernel."""
    out = np.zeros(qs.shape[0], dtype=np.bool_)
    for p in range(qs.shape[0]):
        seg = fk_segments(qs[p], parent, origin, axis, channel, link_frame, link_a, link_b)
        out[p] = first_collision(seg, radii, pairs) >= 0
    return out


@numba.njit(cache=True, nogil=True)
def first_pose_that(colliding, qs, parent, origin, axis, channel, link_frame, link_a, link_b, radii, pairs):
    """(N, 42) poses -> the index of the first one that self-collides (`colliding`) or is free
    (not `colliding`), -1 when none: the check stops there."""
    for p in range(qs.shape[0]):
        seg = fk_segments(qs[p], parent, origin, axis, channel, link_frame, link_a, link_b)
        if (first_collision(seg, radii, pairs) >= 0) == colliding:
            return p
    return -1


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
        frames = robot.frames
        self._model = (
            np.array([f.parent for f in frames], dtype=np.int64),
            np.array([f.origin_m for f in frames]),
            np.array([f.axis if f.axis is not None else np.zeros(3) for f in frames]),
            np.array([f.channel for f in frames], dtype=np.int64),
            np.array([c.frame for c in robot.links], dtype=np.int64),
            np.array([c.a_m for c in robot.links]),
            np.array([c.b_m for c in robot.links]),
        )

    # ---- fast path ---------------------------------------------------------------------------
    def warm_up(self) -> None:
        """Compile the numba kernels (cached on disk) before anything time-critical runs: a
        kernel's first call loads it from the cache (~15 ms), so the first colliding gesture
        request would pay for `contacts` otherwise."""
        self.collides(self.robot.neutral)
        self.collides_batch(self.robot.neutral[None])
        self.first_colliding(self.robot.neutral[None])
        self.first_free(self.robot.neutral[None])
        self.contacts(self.robot.neutral)

    def collides(self, q: np.ndarray) -> bool:
        return bool(self.collides_batch(np.asarray(q, dtype=float)[None])[0])

    def collides_batch(self, q: np.ndarray) -> np.ndarray:
        """(N, 42) -> (N,) bool; one numba call (nogil), FK included."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        return poses_collide(q, *self._model, self.radii, self.pairs)

    def first_colliding(self, q: np.ndarray) -> int:
        """(N, 42) -> the first self-colliding pose's index, -1 when none."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        return int(first_pose_that(True, q, *self._model, self.radii, self.pairs))

    def first_free(self, q: np.ndarray) -> int:
        """(N, 42) -> the first collision-free pose's index, -1 when none."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        return int(first_pose_that(False, q, *self._model, self.radii, self.pairs))

    def segments(self, q: np.ndarray) -> np.ndarray:
        """Capsule end points (L, 2, 3) of one pose by the numba FK."""
        return fk_segments(np.asarray(q, dtype=float), *self._model)

    def clearances(self, q: np.ndarray) -> np.ndarray:
        """(P,) surface distance of each checked pair for one pose."""
        return pair_clearances(self.segments(q), self.radii, self.pairs)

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
        from ..extras import require

        fcl = require("fcl", "the FCL reference checker")  # lazily: the fast path must not need it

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
