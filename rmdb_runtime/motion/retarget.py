"""Retargeting (thesis 3.4, appendix A): human marker trajectories -> robot joint trajectories.

The capture is first registered onto the robot (appendix A, `mocap/registration.py`). Then,
per frame and batched over all frames, damped-least-squares inverse kinematics on the robot
model matches the robot's markers to targets built from the human's *directions* and the
robot's own segment lengths, so a tall subject and a short one drive the robot alike (arm
length normalised):
  torso  pelvis->neck direction        (torso_pitch, torso_roll)
  head   neck->head direction          (neck_pitch, neck_roll)
  arms   shoulder->elbow, elbow->wrist (shoulder pitch/roll/yaw, elbow) per side
Solutions stay inside the joint limits; frames are solved from neutral, smoothed over time,
and refined from the smoothed result, so the trajectory is continuous. The residual (metres
at the elbows and wrists after normalisation) rejects captures the robot cannot follow.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def marker_ik(robot, q, joints, names, targets, iters=25, tol_m=1e-6):
    """Batched damped least squares: move `joints` so markers `names` reach targets (N, M, 3),
    stopping early once every residual is under tol_m."""
    idx = robot.indices(joints)
    mi = _marker_index(robot)
    cols = [mi[n] for n in names]
    lo, hi = robot.lower[idx], robot.upper[idx]
    n = q.shape[0]
    eye = np.eye(len(idx))[None]
    k = len(idx)
    for _ in range(iters):
        # q and its k finite-difference perturbations in one forward-kinematics batch
        qs = np.repeat(q[None], k + 1, axis=0)                       # (k+1, N, 42)
        qs[1 + np.arange(k), :, idx] += FD_STEP_RAD
        ms = marker_positions(robot, qs.reshape(-1, q.shape[1]))[:, cols].reshape(k + 1, n, -1)
        m = ms[0]
        r = targets.reshape(n, -1) - m
        if np.abs(r).max() < tol_m:
            break
        jac = np.transpose((ms[1:] - m[None]) / FD_STEP_RAD, (1, 2, 0))   # (N, 3M, k)
        jt = np.transpose(jac, (0, 2, 1))
        dq = np.linalg.solve(jt @ jac + DAMPING * eye, (jt @ r[:, :, None]))[:, :, 0]
        q[:, idx] = np.clip(q[:, idx] + dq, lo, hi)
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


def retarget(seq: MarkerSequence, robot, correspondences: dict[str, str]) -> Retargeted:
    """`correspondences` maps each robot marker of REQUIRED to a marker of the capture."""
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
            qv = marker_ik(robot, qv, joints, names, np.stack(targets, axis=1))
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
