"""`rmdb bench precision --gesture GAZE|POINT`: thesis 4.2, the precision of parametric
synthesis against the number n of database examples on a regular grid.

n examples are rendered on a grid over the target area, each example's parameter is measured
at its key pose by forward kinematics (GAZE: the direction the eyes look in, head and eyes
together; POINT: the hand's position), 1000 uniformly sampled targets are synthesised by the
Welsch blend of eq. 3.10 over the examples, and the synthesised key pose's parameter is
compared with the target. The examples are made as `rmdb db build` makes the database's
(authored keyframes, DTW-aligned; POINT's hand put on its grid point by the key-pose IK).
"""

from __future__ import annotations

import time

import numpy as np

from ..config import load_config
from ..motiondb.library import GestureLibrary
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
    q = robot.full_frames(ch, poses)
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
        q = robot.full_frames(ex.channels, poses)
        got = gaze_direction(robot, q)
        err = np.linalg.norm(got - targets, axis=1)
        rows[str(n)] = {"grid": list(GAZE_GRIDS[n]), "mean_error_rad": float(err.mean()),
                        "max_error_rad": float(err.max()), "synthesis_ms": synth_ms,
                        "examples": ex.params.round(3).tolist()}
    return {"gesture": "GAZE", "area": GAZE_AREA, "samples": samples, "n": rows,
            "goal_n6_mean_at_most_0.2_rad": rows.get("6", {}).get("mean_error_rad", 1e9) <= 0.2}


def run(gesture: str = "GAZE", ns=None, samples: int = 1000, seed: int = 0, config_path=None,
        correction: bool | None = None) -> dict:
    if gesture.upper() == "GAZE":
        return run_gaze(tuple(ns or (6, 8, 14)), samples, seed, config_path)
    return run_point(tuple(ns or (4, 5, 9, 16)), samples, seed, config_path, correction)


# Thesis 4.2.1: the target area is the square (x, 400 mm, z), -100 <= x <= 400 mm, 300 <= z <= 800
# mm, drawn in an "xz plane" (Fig. 4.13). Read with the thesis' robot axes (x lateral, y forward,
# z up) it is a vertical square 0.4 m in front of the robot from 0.3 to 0.8 m high, around the
# pointing shoulder, which the arm reaches everywhere; our axes are x lateral (+ = the robot's
# left), y up, z forward, so in ours it is x in [-0.1, 0.4], y in [0.3, 0.8], z = 0.4.
POINT_AREA = {"x": (-0.1, 0.4), "y": (0.3, 0.8), "z": 0.4}       # metres, our axes
POINT_GRIDS = {4: "corners", 5: "corners+centre", 9: (3, 3), 16: (4, 4)}


def _grid_points(n: int) -> np.ndarray:
    (x0, x1), (y0, y1), z = POINT_AREA["x"], POINT_AREA["y"], POINT_AREA["z"]
    corners = [(x, y, z) for x in (x0, x1) for y in (y0, y1)]
    if n == 4:
        return np.array(corners)
    if n == 5:
        return np.array(corners + [(0.5 * (x0 + x1), 0.5 * (y0 + y1), z)])
    nx, ny = POINT_GRIDS[n]
    return np.array([(x, y, z) for x in np.linspace(x0, x1, nx) for y in np.linspace(y0, y1, ny)])


def reachable(robot, points: np.ndarray, margin_m: float = 0.02) -> np.ndarray:
    """Points the left hand can reach: within the straight arm's length of the shoulder."""
    from ..robot.kinematics import marker

    q = robot.pose({"elbow_l": robot.channels[robot.index("elbow_l")].lower})[None]
    shoulder = marker(robot, q, "shoulder_l")[0]
    arm_m = np.linalg.norm(marker(robot, q, "hand_l")[0] - shoulder)
    return np.linalg.norm(points - shoulder, axis=1) <= arm_m - margin_m


def _point_examples(robot, lib, n: int):
    """n database examples on the grid, built as `rmdb db build` builds POINT's."""
    from ..motiondb.build import hand_examples
    from ..motion.key_pose import hand_positions

    grid = _grid_points(n)
    ref, frames, _ = hand_examples(robot, lib, "POINT", grid)
    key, ch = ref.key_frames[0], ref.channels
    params = hand_positions(robot, frames[:, key], ch)
    lo = np.array([POINT_AREA["x"][0], POINT_AREA["y"][0], POINT_AREA["z"] - 0.1])
    hi = np.array([POINT_AREA["x"][1], POINT_AREA["y"][1], POINT_AREA["z"] + 0.1])
    return ExampleSet("POINT", ch, frames, key, params, ("x", "y", "z"), lo, hi), grid


def run_point(ns=(4, 5, 9, 16), samples: int = 1000, seed: int = 0, config_path=None,
              correction: bool | None = None) -> dict:
    """Mean and max hand error over `samples` uniform targets, without and with the key-pose
    correction (`correction` None: both; True/False: only that one, as the CLI asks)."""
    from ..motion.key_pose import correct_key_pose, hand_positions

    cfg = load_config(config_path)
    robot = load_description(cfg.robot_description)
    lib = GestureLibrary(robot, cfg.gestures_directory, cfg.executor.rate_hz)
    rng = np.random.default_rng(seed)
    targets = np.column_stack([rng.uniform(*POINT_AREA["x"], samples), rng.uniform(*POINT_AREA["y"], samples),
                               np.full(samples, POINT_AREA["z"])])
    rows = {}
    for n in ns:
        ex, grid = _point_examples(robot, lib, n)
        t0 = time.perf_counter()
        synth = np.array([ex.synthesize(t) for t in targets])           # (S, T, D)
        synth_ms = 1e3 * (time.perf_counter() - t0) / samples
        row = {"grid": grid.round(3).tolist(), "examples_off_grid_max_m":
               float(np.linalg.norm(ex.params - grid, axis=1).max()), "synthesis_ms": synth_ms}
        if correction is not True:
            err = np.linalg.norm(hand_positions(robot, synth[:, ex.key_frame], ex.channels) - targets, axis=1)
            row.update(mean_error_m=float(err.mean()), max_error_m=float(err.max()))
        if correction is not False:
            t1 = time.perf_counter()
            corrected = correct_key_pose(robot, synth, ex.channels, ex.key_frame, targets)
            row["correction_ms"] = 1e3 * (time.perf_counter() - t1) / samples
            err_c = np.linalg.norm(hand_positions(robot, corrected[:, ex.key_frame], ex.channels) - targets, axis=1)
            row.update(corrected_mean_error_m=float(err_c.mean()), corrected_max_error_m=float(err_c.max()))
        rows[str(n)] = row
    goals = {}
    if correction is not True:
        means = [rows[str(n)]["mean_error_m"] for n in ns]
        goals["monotonic_without_correction"] = all(a > b for a, b in zip(means, means[1:]))
        goals["n5_mean_at_most_100mm"] = rows.get("5", {}).get("mean_error_m", 1e9) <= 0.1
    if correction is not False:
        goals["n5_corrected_at_most_10mm"] = rows.get("5", {}).get("corrected_mean_error_m", 1e9) <= 0.01
    return {"gesture": "POINT", "area": POINT_AREA, "axes": "x lateral (+ left), y up, z forward",
            "samples": samples, "arm": "left", "reachable_share": float(reachable(robot, targets).mean()),
            "n": rows, "goals": goals}
