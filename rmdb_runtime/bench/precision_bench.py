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
    from ..errors import RmdbError

    raise RmdbError(f"--gesture {gesture}: only GAZE is measured until the motion database (issue 6) "
                    "gives POINT its hand-position parameter")
