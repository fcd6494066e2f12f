"""`rmdb bench precision --gesture GAZE|POINT`: thesis 4.2, the precision of parametric
synthesis against the number n of database examples on a regular grid.

n examples are rendered on a grid over the target area, each example's parameter is measured
at its key pose by forward kinematics (GAZE: the direction the eyes look in, head and eyes
together; POINT: the hand's position), 1000 uniformly sampled targets are synthesised by the
Welsch blend of eq. 3.10 over the examples, and the synthesised key pose's parameter is
compared with the target. Until the motion database of issue 6 exists, the examples come
from the authored keyframe gestures.
"""

from __future__ import annotations

import time

import numpy as np

from ..config import load_config
from ..gesture_library import GestureLibrary
from ..motion.synthesis import ExampleSet
from ..robot import load_description
from ..robot.kinematics import frame_transforms

GAZE_AREA = {"phi": (-1.0, 1.0), "theta": (-0.5, 0.5)}
GAZE_GRIDS = {6: (3, 2), 8: (4, 2), 14: (7, 2)}


def gaze_direction(robot, q: np.ndarray) -> np.ndarray:
    """(N, 42) poses -> (N, 2) measured (phi, theta): the head frame's rotation (FK) applied
    to the eyes' mean yaw and their pitch."""
    rot, _ = frame_transforms(robot, q)
    head = [f.name for f in robot.frames].index("head")
    yaw = 0.5 * (q[:, robot.index("eye_yaw_l")] + q[:, robot.index("eye_yaw_r")])
    pitch = q[:, robot.index("eye_pitch")]
    d_head = np.stack([np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)], axis=1)
    d = np.einsum("nij,nj->ni", rot[:, head], d_head)
    return np.stack([np.arctan2(d[:, 0], d[:, 2]), np.arctan2(d[:, 1], np.hypot(d[:, 0], d[:, 2]))], axis=1)


def _gaze_examples(robot, lib, n: int) -> ExampleSet:
    nx, ny = GAZE_GRIDS[n]
    phis = np.linspace(*GAZE_AREA["phi"], nx)
    thetas = np.linspace(*GAZE_AREA["theta"], ny)
    poses, ch = [], None
    for phi in phis:
        for theta in thetas:
            traj = lib.synthesize("GAZE", {"phi": float(phi), "theta": float(theta)})
            ch = traj.channels
            poses.append(traj.positions[-1])          # GAZE is a pose: its key frame is its end
    poses = np.array(poses)
    q = np.repeat(robot.neutral[None], len(poses), axis=0)
    q[:, ch] = poses
    params = gaze_direction(robot, q)
    lo = np.array([GAZE_AREA["phi"][0], GAZE_AREA["theta"][0]])
    hi = np.array([GAZE_AREA["phi"][1], GAZE_AREA["theta"][1]])
    return ExampleSet("GAZE", ch, poses[:, None, :], 0, params, ("phi", "theta"), lo, hi)


def run_gaze(ns=(6, 8, 14), samples: int = 1000, seed: int = 0, config_path=None) -> dict:
    cfg = load_config(config_path)
    robot = load_description(cfg.robot_description)
    lib = GestureLibrary(robot, cfg.gestures_directory, cfg.executor.rate_hz)
    rng = np.random.default_rng(seed)
    targets = np.column_stack([rng.uniform(*GAZE_AREA["phi"], samples), rng.uniform(*GAZE_AREA["theta"], samples)])
    rows = {}
    for n in ns:
        ex = _gaze_examples(robot, lib, n)
        t0 = time.perf_counter()
        poses = np.array([ex.synthesize(t)[0] for t in targets])
        synth_ms = 1e3 * (time.perf_counter() - t0) / samples
        q = np.repeat(robot.neutral[None], samples, axis=0)
        q[:, ex.channels] = poses
        got = gaze_direction(robot, q)
        err = np.linalg.norm(got - targets, axis=1)
        rows[str(n)] = {"grid": list(GAZE_GRIDS[n]), "mean_error_rad": float(err.mean()),
                        "max_error_rad": float(err.max()), "synthesis_ms": synth_ms,
                        "examples": ex.params.round(3).tolist()}
    return {"gesture": "GAZE", "area": GAZE_AREA, "samples": samples, "n": rows,
            "goal_n6_mean_at_most_0.2_rad": rows.get("6", {}).get("mean_error_rad", 1e9) <= 0.2}


def run(gesture: str = "GAZE", ns=None, samples: int = 1000, seed: int = 0, config_path=None) -> dict:
    if gesture.upper() == "GAZE":
        return run_gaze(tuple(ns or (6, 8, 14)), samples, seed, config_path)
    return run_point(tuple(ns or (4, 5, 9, 16)), samples, seed, config_path)


POINT_AREA = {"x": (-0.1, 0.4), "y": 0.4, "z": (0.3, 0.8)}       # thesis 4.2.1, metres
POINT_GRIDS = {4: "corners", 5: "corners+centre", 9: (3, 3), 16: (4, 4)}
ARM_L = ("shoulder_pitch_l", "shoulder_roll_l", "shoulder_yaw_l", "elbow_l")
FAR_M = 2.0      # the authored POINT aims at a far point along the shoulder->target direction


def _grid_points(n: int) -> np.ndarray:
    (x0, x1), y, (z0, z1) = POINT_AREA["x"], POINT_AREA["y"], POINT_AREA["z"]
    corners = [(x, y, z) for x in (x0, x1) for z in (z0, z1)]
    if n == 4:
        return np.array(corners)
    if n == 5:
        return np.array(corners + [(0.5 * (x0 + x1), y, 0.5 * (z0 + z1))])
    nx, nz = POINT_GRIDS[n]
    return np.array([(x, y, z) for x in np.linspace(x0, x1, nx) for z in np.linspace(z0, z1, nz)])


def _hand(robot, q):
    from ..robot.kinematics import marker

    return marker(robot, q, "hand_l")


def correct_key_pose(robot, frames: np.ndarray, channels: np.ndarray, key: int, targets: np.ndarray) -> np.ndarray:
    """Beyond the thesis: a small IK step at the key pose brings the hand onto the target, the
    change spread over the stroke with a min-jerk ramp (0 at the start, 1 from the key frame)
    so the blend keeps its shape. frames: (N, T, D) over `channels`; targets (N, 3)."""
    from ..motion.blend import min_jerk
    from ..motion.retarget import _ik

    n = frames.shape[0]
    q = np.repeat(robot.neutral[None], n, axis=0)
    q[:, channels] = frames[:, key]
    before = q.copy()
    q = _ik(robot, q, ARM_L, ["hand_l"], targets[:, None, :], iters=15)
    dq = (q - before)[:, channels]                                   # (N, D)
    ramp = min_jerk(np.clip(np.arange(frames.shape[1]) / max(key, 1), 0.0, 1.0))
    out = frames + ramp[None, :, None] * dq[:, None, :]
    return np.clip(out, robot.lower[channels], robot.upper[channels])


def reachable(robot, points: np.ndarray, margin_m: float = 0.02) -> np.ndarray:
    """Points the left hand can reach: within the straight arm's length of the shoulder."""
    from ..robot.kinematics import marker

    q = robot.pose({"elbow_l": robot.channels[robot.index("elbow_l")].lower})[None]
    shoulder = marker(robot, q, "shoulder_l")[0]
    arm_m = np.linalg.norm(marker(robot, q, "hand_l")[0] - shoulder)
    return np.linalg.norm(points - shoulder, axis=1) <= arm_m - margin_m


def _point_examples(robot, lib, n: int):
    from ..robot.kinematics import marker

    grid = _grid_points(n)
    shoulder = marker(robot, robot.neutral[None], "shoulder_l")[0]
    from ..motion.dtw import warp_to

    rendered = []
    for p in grid:
        d = (p - shoulder) / np.linalg.norm(p - shoulder)
        far = shoulder + FAR_M * d
        rendered.append(lib.synthesize("POINT", {"x": float(far[0]), "y": float(np.clip(far[1], 0.3, 2.0)),
                                                 "z": float(np.clip(far[2], 0.5, 4.0)), "side": 1.0}))
    # align every example to the one nearest the area's centre (DTW, thesis 3.4.3)
    centre = np.array([np.mean(POINT_AREA["x"]), POINT_AREA["y"], np.mean(POINT_AREA["z"])])
    ref = rendered[int(np.argmin(np.linalg.norm(grid - centre, axis=1)))]
    key, ch = ref.key_frames[0], ref.channels
    trajs = [warp_to(ref.positions, r.positions) for r in rendered]
    frames = correct_key_pose(robot, np.array(trajs), ch, key, grid)   # the database example sits there
    q = np.repeat(robot.neutral[None], len(grid), axis=0)
    q[:, ch] = frames[:, key]
    params = _hand(robot, q)
    lo = np.array([POINT_AREA["x"][0], POINT_AREA["y"] - 0.1, POINT_AREA["z"][0]])
    hi = np.array([POINT_AREA["x"][1], POINT_AREA["y"] + 0.1, POINT_AREA["z"][1]])
    return ExampleSet("POINT", ch, frames, key, params, ("x", "y", "z"), lo, hi), grid


def run_point(ns=(4, 5, 9, 16), samples: int = 1000, seed: int = 0, config_path=None) -> dict:
    cfg = load_config(config_path)
    robot = load_description(cfg.robot_description)
    lib = GestureLibrary(robot, cfg.gestures_directory, cfg.executor.rate_hz)
    rng = np.random.default_rng(seed)
    targets = np.column_stack([rng.uniform(*POINT_AREA["x"], samples), np.full(samples, POINT_AREA["y"]),
                               rng.uniform(*POINT_AREA["z"], samples)])
    rows = {}
    for n in ns:
        ex, grid = _point_examples(robot, lib, n)
        t0 = time.perf_counter()
        synth = np.array([ex.synthesize(t) for t in targets])           # (S, T, D)
        synth_ms = 1e3 * (time.perf_counter() - t0) / samples
        q = np.repeat(robot.neutral[None], samples, axis=0)
        q[:, ex.channels] = synth[:, ex.key_frame]
        err = np.linalg.norm(_hand(robot, q) - targets, axis=1)
        t1 = time.perf_counter()
        corrected = correct_key_pose(robot, synth, ex.channels, ex.key_frame, targets)
        corr_ms = 1e3 * (time.perf_counter() - t1) / samples
        q[:, ex.channels] = corrected[:, ex.key_frame]
        err_c = np.linalg.norm(_hand(robot, q) - targets, axis=1)
        reach = np.linalg.norm(ex.params - grid, axis=1)
        ok = reachable(robot, targets)
        rows[str(n)] = {"mean_error_m": float(err.mean()), "max_error_m": float(err.max()),
                        "reachable_share": float(ok.mean()),
                        "reachable_mean_error_m": float(err[ok].mean()),
                        "reachable_corrected_mean_error_m": float(err_c[ok].mean()),
                        "reachable_corrected_max_error_m": float(err_c[ok].max()),
                        "corrected_mean_error_m": float(err_c.mean()), "corrected_max_error_m": float(err_c.max()),
                        "examples_off_grid_max_m": float(reach.max()),
                        "synthesis_ms": synth_ms, "correction_ms": corr_ms}
    means = [rows[str(n)]["mean_error_m"] for n in ns]
    return {"gesture": "POINT", "area": POINT_AREA, "samples": samples, "arm": "left", "n": rows,
            "goals": {"monotonic_without_correction": all(a > b for a, b in zip(means, means[1:])),
                      "n5_mean_at_most_100mm": rows.get("5", {}).get("mean_error_m", 1e9) <= 0.1,
                      "n5_corrected_at_most_10mm": rows.get("5", {}).get("corrected_mean_error_m", 1e9) <= 0.01,
                      "n5_corrected_at_most_10mm_where_reachable":
                          rows.get("5", {}).get("reachable_corrected_mean_error_m", 1e9) <= 0.01}}
