"""Retargeting (thesis 3.4, appendix A): human marker trajectories -> robot joint trajectories.

The capture is first registered onto the robot (appendix A, `mocap/registration.py`). Then,
per frame and batched over all frames, damped-least-squares inverse kinematics on the robot
model matches the robot's markers to targets built from the human's *directions* and the
robot's own segment lengths, so a tall subject and a short one drive the robot alike (arm
length normalised):
  torso  pelvis->neck direction        (torso_pitch, torso_roll)
  head   neck->head direction          (neck_pitch, neck_roll)
  arms   shoulder->elbow, elbow->wrist (shoulder pitch/roll/yaw, elbow) per side
Solutions stay inside the joint limits. The first pass is branch-continuous: each frame is
solved from the previous frame's solution, and afresh from neutral, and the fresh solution is
taken only when it fits BRANCH_SWITCH_M closer (with the hand overhead the shoulder has two
equally good solutions, and solving every frame afresh flipped between them: a wave's shoulder
jumped ~2.8 rad between frames). The result is smoothed over time and refined from the
smoothed poses, so the trajectory is continuous. The residual (metres
at the elbows and wrists after normalisation) rejects captures the robot cannot follow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..robot.kinematics import marker_positions
from .mocap.marker_sequence import MarkerSequence

CHAINS = (  # (robot joints, (from marker, to marker) segments whose direction they follow)
    (("torso_pitch", "torso_roll"), (("pelvis", "neck"),)),
    (("neck_pitch", "neck_roll"), (("neck", "head"),)),
    (("shoulder_pitch_l", "shoulder_roll_l", "shoulder_yaw_l", "elbow_l"),
     (("shoulder_l", "elbow_l"), ("elbow_l", "wrist_l"))),
    (("shoulder_pitch_r", "shoulder_roll_r", "shoulder_yaw_r", "elbow_r"),
     (("shoulder_r", "elbow_r"), ("elbow_r", "wrist_r"))),
)
REQUIRED = ("pelvis", "neck", "head", "shoulder_l", "elbow_l", "wrist_l", "shoulder_r", "elbow_r", "wrist_r")
FD_STEP_RAD = 1e-4
DAMPING = 1e-3
SMOOTH_FRAMES = 5
BRANCH_SWITCH_M = 0.02   # a frame leaves the previous frame's IK branch only for a fit this much closer
VELOCITY_SHARE = 0.9     # retargeted motion stays under this share of each velocity limit
MAX_STRETCH = 2.0        # a capture too fast for the valves is played at most this much slower


@dataclass
class Retargeted:
    q: np.ndarray              # (T, 42) channel frames, unlisted channels at neutral, within
                               # the velocity limits (limit_velocity)
    error_m: np.ndarray        # (T,) RMS elbow/wrist residual of the pose fit, after normalisation
    rate_hz: float
    q_fit: np.ndarray | None = None   # the fitted poses before any velocity limiting

    @property
    def mean_error_m(self) -> float:
        return float(np.nanmean(self.error_m))


def _marker_index(robot) -> dict[str, int]:
    return {name: k for k, (name, _f, _o) in enumerate(robot.markers)}


_CHAINS_CACHE: dict = {}


def _chain(robot, cols: tuple[int, ...]):
    """The model frames markers `cols` hang from with all their ancestors, parents first, as
    arrays for `_chain_kernel`: (parent (local index, -1 root), origin, axis (0 when fixed),
    channel (-1 when fixed), each marker's local frame, its offset)."""
    key = (id(robot), cols)
    hit = _CHAINS_CACHE.get(key)
    if hit is not None and hit[0] is robot:
        return hit[1]
    need = set()
    for c in cols:
        f = robot.markers[c][1]
        while f >= 0 and f not in need:
            need.add(f)
            f = robot.frames[f].parent
    chain = sorted(need)             # frames are listed parents first
    local = {f: k for k, f in enumerate(chain)}
    frames = [robot.frames[f] for f in chain]
    arrays = (np.array([local[fr.parent] if fr.parent >= 0 else -1 for fr in frames], np.int64),
              np.array([fr.origin_m for fr in frames], float).reshape(-1, 3),
              np.array([fr.axis if fr.axis is not None else np.zeros(3) for fr in frames], float).reshape(-1, 3),
              np.array([fr.channel if fr.axis is not None else -1 for fr in frames], np.int64),
              np.array([local[robot.markers[c][1]] for c in cols], np.int64),
              np.array([robot.markers[c][2] for c in cols], float).reshape(-1, 3))
    _CHAINS_CACHE[key] = (robot, arrays)
    return arrays


@numba.njit(cache=True, nogil=True)
def _chain_kernel(q, parent, origin, axis, channel, mframe, moff):
    n, nf, nm = q.shape[0], parent.shape[0], mframe.shape[0]
    out = np.empty((n, nm, 3))
    rot = np.empty((nf, 3, 3))
    pos = np.empty((nf, 3))
    for i in range(n):
        for f in range(nf):
            p = parent[f]
            for a in range(3):
                acc = 0.0 if p < 0 else pos[p, a]
                for b in range(3):
                    acc += (1.0 if a == b else 0.0) * origin[f, b] if p < 0 else rot[p, a, b] * origin[f, b]
                pos[f, a] = acc
            if channel[f] < 0:
                for a in range(3):
                    for b in range(3):
                        rot[f, a, b] = rot[p, a, b] if p >= 0 else (1.0 if a == b else 0.0)
            else:
                x, y, z = axis[f, 0], axis[f, 1], axis[f, 2]
                s, c = np.sin(q[i, channel[f]]), np.cos(q[i, channel[f]])
                t = 1.0 - c            # Rodrigues' rotation about the unit axis
                r = np.array([[c + t * x * x, t * x * y - s * z, t * x * z + s * y],
                              [t * x * y + s * z, c + t * y * y, t * y * z - s * x],
                              [t * x * z - s * y, t * y * z + s * x, c + t * z * z]])
                for a in range(3):
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += (rot[p, a, k] if p >= 0 else (1.0 if a == k else 0.0)) * r[k, b]
                        rot[f, a, b] = acc
        for m in range(nm):
            f = mframe[m]
            for a in range(3):
                acc = pos[f, a]
                for b in range(3):
                    acc += rot[f, a, b] * moff[m, b]
                out[i, m, a] = acc
    return out


def chain_marker_positions(robot, q: np.ndarray, cols: tuple[int, ...]) -> np.ndarray:
    """Markers `cols` (indices into robot.markers) of poses q (N, 42) -> (N, M, 3): forward
    kinematics along their chains only (an arm is a few of the model's frames), compiled; the
    same numbers as `marker_positions(robot, q)[:, cols]` at a fraction of the cost."""
    return _chain_kernel(np.ascontiguousarray(q, dtype=float), *_chain(robot, cols))


@numba.njit(cache=True, nogil=True)
def _dls_step(qi, qs, idx, target, fd_step, damping, parent, origin, axis, channel, mframe, moff):
    """One damped-least-squares step for pose qi (finite-difference Jacobian of the markers along
    their chains): (the step over idx, the largest residual before it). qs: scratch (k+1, 42)."""
    k, nm = idx.shape[0], mframe.shape[0]
    for j in range(k + 1):
        qs[j] = qi
        if j > 0:
            qs[j, idx[j - 1]] += fd_step
    ms = _chain_kernel(qs, parent, origin, axis, channel, mframe, moff).reshape(k + 1, nm * 3)
    r = target - ms[0]
    jac = np.empty((nm * 3, k))
    for j in range(k):
        jac[:, j] = (ms[j + 1] - ms[0]) / fd_step
    a = jac.T @ jac + damping * np.eye(k)
    return np.linalg.solve(a, jac.T @ r), np.abs(r).max()


@numba.njit(cache=True, nogil=True)
def _ik_kernel(q, idx, lo, hi, targets, iters, tol_m, fd_step, damping, parent, origin, axis, channel, mframe, moff):
    """marker_ik's loop, compiled: every pose steps together until every residual is under tol_m."""
    n, k = q.shape[0], idx.shape[0]
    qs = np.empty((k + 1, q.shape[1]))
    for _ in range(iters):
        worst = 0.0
        steps = np.zeros((n, k))
        for i in range(n):
            steps[i], w = _dls_step(q[i], qs, idx, targets[i], fd_step, damping,
                                    parent, origin, axis, channel, mframe, moff)
            worst = max(worst, w)
        if worst < tol_m:
            break
        for i in range(n):
            for j in range(k):
                q[i, idx[j]] = min(max(q[i, idx[j]] + steps[i, j], lo[j]), hi[j])
    return q


@numba.njit(cache=True, nogil=True)
def _solve_pose(qi, qs, idx, lo, hi, target, iters, tol_m, fd_step, damping,
                parent, origin, axis, channel, mframe, moff):
    """Pose qi (in place) iterated until its largest residual is under tol_m -> its residual
    norm (m) at the end."""
    k = idx.shape[0]
    for _ in range(iters):
        step, w = _dls_step(qi, qs, idx, target, fd_step, damping, parent, origin, axis, channel, mframe, moff)
        if w < tol_m:
            break
        for j in range(k):
            qi[idx[j]] = min(max(qi[idx[j]] + step[j], lo[j]), hi[j])
    qs[0] = qi
    m = _chain_kernel(qs[:1], parent, origin, axis, channel, mframe, moff).reshape(-1)
    return np.sqrt(np.sum((target - m) ** 2))


@numba.njit(cache=True, nogil=True)
def _ik_sequence_kernel(q, idx, lo, hi, targets, iters, tol_m, fd_step, damping, switch_m,
                        parent, origin, axis, channel, mframe, moff):
    """marker_ik over a time series, branch-continuous: frame i is solved from frame i-1's
    solution, and from its own q (the fresh start every frame used to get); the fresh solution
    is taken only when it reaches the targets switch_m closer (the arm must change branch, e.g.
    at a joint limit), so a wave stays on the branch it is on instead of flipping between two
    equally good ones from frame to frame."""
    n, k = q.shape[0], idx.shape[0]
    qs = np.empty((k + 1, q.shape[1]))
    warm = np.empty(q.shape[1])
    for i in range(n):
        fresh = _solve_pose(q[i], qs, idx, lo, hi, targets[i], iters, tol_m, fd_step, damping,
                            parent, origin, axis, channel, mframe, moff)
        if i == 0:
            continue
        warm[:] = q[i]
        for j in range(k):
            warm[idx[j]] = q[i - 1, idx[j]]
        kept = _solve_pose(warm, qs, idx, lo, hi, targets[i], iters, tol_m, fd_step, damping,
                           parent, origin, axis, channel, mframe, moff)
        if kept <= fresh + switch_m:
            q[i] = warm
    return q


def marker_ik(robot, q, joints, names, targets, iters=25, tol_m=1e-6, sequence=False):
    """Batched damped least squares: move `joints` so markers `names` reach targets (N, M, 3),
    stopping early once every residual is under tol_m. Compiled, with forward kinematics along
    the markers' chains only (`chain_marker_positions`): a key-pose correction is a fraction of
    a millisecond. `sequence`: q's rows are successive frames, each solved from the previous
    frame's solution (`_ik_sequence_kernel`)."""
    idx = np.asarray(robot.indices(joints), dtype=np.int64)
    mi = _marker_index(robot)
    cols = tuple(mi[n] for n in names)
    lo, hi = robot.lower[idx].astype(float), robot.upper[idx].astype(float)
    n = q.shape[0]
    t = np.ascontiguousarray(np.asarray(targets, dtype=float).reshape(n, -1))
    args = (np.ascontiguousarray(q, dtype=float), idx, lo, hi, t, int(iters), float(tol_m), FD_STEP_RAD, DAMPING)
    if sequence:
        out = _ik_sequence_kernel(*args, BRANCH_SWITCH_M, *_chain(robot, cols))
    else:
        out = _ik_kernel(*args, *_chain(robot, cols))
    q[...] = out
    return q


def _smooth(x: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or len(x) < k:
        return x
    pad = k // 2
    xp = np.pad(x, ((pad, pad), (0, 0)), mode="edge")
    kernel = np.ones(k) / k
    return np.stack([np.convolve(xp[:, c], kernel, mode="valid") for c in range(x.shape[1])], axis=1)


def limit_velocity(q: np.ndarray, vmax: np.ndarray, rate_hz: float) -> np.ndarray:
    """Frames (T, D) with every step within vmax / rate_hz, in a forward and a backward pass
    averaged, so the limited motion neither lags nor leads. A capture the valves cannot follow
    (a fast wave, an IK branch flip near a joint limit) becomes the fastest motion they can."""
    step = vmax / rate_hz

    def one_way(x):
        out = x.copy()
        for k in range(1, len(x)):
            out[k] = out[k - 1] + np.clip(x[k] - out[k - 1], -step, step)
        return out

    fwd = one_way(q)
    bwd = one_way(q[::-1])[::-1]
    return one_way(0.5 * (fwd + bwd))       # the average of two feasible paths, made feasible


def retarget(seq: MarkerSequence, robot, correspondences: dict[str, str], continuous: bool = True) -> Retargeted:
    """`correspondences` maps each robot marker of REQUIRED to a marker of the capture.
    `continuous` (the default): the first pass solves frame after frame, each from the one
    before (branch-continuous); else every frame from neutral, as before."""
    missing = [m for m in REQUIRED if m not in correspondences]
    if missing:
        raise ValueError(f"retargeting needs capture markers for {missing}")
    human = {m: seq.positions_m[:, seq.index(correspondences[m])] for m in REQUIRED}
    ok = np.all([np.isfinite(v).all(axis=1) for v in human.values()], axis=0)
    t = len(ok)
    mi = _marker_index(robot)
    q = np.repeat(robot.neutral[None], t, axis=0)
    err = np.full(t, np.nan)
    if not ok.any():
        return Retargeted(q, err, seq.rate_hz, q.copy())
    qv = q[ok]
    neutral = marker_positions(robot, robot.neutral[None])[0]
    length = {(a, b): float(np.linalg.norm(neutral[mi[b]] - neutral[mi[a]]))      # the robot's own
              for _j, segments in CHAINS for a, b in segments}
    direction = {}
    for _j, segments in CHAINS:
        for a, b in segments:
            d = human[b][ok] - human[a][ok]
            direction[(a, b)] = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    for stage in range(2):
        for joints, segments in CHAINS:
            names, targets = [], []
            base = marker_positions(robot, qv)
            for a, b in segments:
                names.append(b)
                start = base[:, mi[a]] if not targets else targets[-1]
                targets.append(start + length[(a, b)] * direction[(a, b)])
            qv = marker_ik(robot, qv, joints, names, np.stack(targets, axis=1),
                           sequence=continuous and stage == 0)
        if stage == 0:       # continuity: smooth the independent per-frame solutions, refine
            qv = _smooth(qv, SMOOTH_FRAMES)
            qv = np.clip(qv, robot.lower, robot.upper)
    q_fit = q.copy()
    q_fit[ok] = qv
    q[ok] = limit_velocity(qv, VELOCITY_SHARE * robot.velocity_limit, seq.rate_hz)
    # residual of the pose fit at the elbows and wrists against the normalised targets
    res = []
    m = marker_positions(robot, qv)
    for _joints, segments in CHAINS[2:]:
        start = m[:, mi[segments[0][0]]]
        for a, b in segments:
            target = start + length[(a, b)] * direction[(a, b)]
            res.append(np.linalg.norm(m[:, mi[b]] - target, axis=1))
            start = target
    err[ok] = np.sqrt(np.mean(np.square(res), axis=0))
    return Retargeted(q, err, seq.rate_hz, q_fit)


def playable(robot, q: np.ndarray, rate_hz: float, max_stretch: float = MAX_STRETCH) -> tuple[np.ndarray, float]:
    """Fitted frames (T, 42) -> frames the valves can follow, and the time stretch used: a
    capture faster than VELOCITY_SHARE of the limits (its 99th-percentile frame, so a lone IK
    branch flip does not slow the whole clip) is played uniformly slower, up to max_stretch,
    keeping its shape; what is still too fast is rate-limited (limit_velocity)."""
    vmax = VELOCITY_SHARE * robot.velocity_limit
    stretch = 1.0
    if len(q) > 2:
        ratio = (np.abs(np.diff(q, axis=0)) * rate_hz / vmax).max(axis=1)
        stretch = float(np.clip(np.percentile(ratio, 99), 1.0, max_stretch))
    if stretch > 1.0:
        n = int(round((len(q) - 1) * stretch)) + 1
        t_old, t_new = np.arange(len(q)), np.linspace(0, len(q) - 1, n)
        q = np.stack([np.interp(t_new, t_old, q[:, c]) for c in range(q.shape[1])], axis=1)
    return limit_velocity(q, vmax, rate_hz), stretch
