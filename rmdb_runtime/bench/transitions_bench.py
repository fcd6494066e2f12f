"""`rmdb bench transitions`: interrupt gestures of the shipped library at random ticks toward
random next gestures and parameters, then the thesis' 4.3 study (experiments/
interruption_study.py: the Fig. 4.17 collision case with avoidance on and off, and the 264
SHAKE_BOTH -> FLEX_MUSCLE -> SPREAD_BOTH trials at 0.33 s with the hand-speed mean and SD of
Fig. 4.21 for ours, Direct Connection, Linear Interpolation and Motion Graph), on the
virtual-clock executor with the transition planner inline (its own timing is measured with
perf_counter).

Reports planning time percentiles, the share of each method, collisions found by FCL on every
executed frame, key-pose error, and OMPL RRTConnect on the problems that needed the RRT, with
the same collision checker.
"""

from __future__ import annotations

import time

import numpy as np

from ..experiments.interruption_study import InterruptionStudy, load_trial_parts, study_goals, window_speeds
from ..experiments.transition_trial import RATE_HZ, InterruptionTrial, full_trajectory, hand_positions_lr
from ..motion.planning.transition import TransitionPlanner


def _random_params(info: dict, rng) -> dict:
    out = {}
    for k, p in info["parameters"].items():
        if k in ("speed", "side"):
            continue
        v = rng.uniform(p["min"], p["max"])
        out[k] = int(round(v)) if p["integer"] else float(v)
    return out


def run(trials: int = 100, seed: int = 0, ompl: bool = True, config_path=None, study: bool = True) -> dict:
    cfg, robot, checker, lib, planner = load_trial_parts(config_path)
    rng = np.random.default_rng(seed)
    runner = InterruptionTrial(robot, lib, planner)
    names = [n for n in lib.names() if lib.layer_of(n) == "gesture"]

    records, problems, executed_frames, speeds = [], [], [], []
    for _ in range(trials):
        a, b = names[rng.integers(len(names))], names[rng.integers(len(names))]
        pa, pb = _random_params(lib.info(a), rng), _random_params(lib.info(b), rng)
        n_a = lib.synthesize(a, pa).n_frames
        at = int(rng.integers(1, max(2, n_a - 1)))
        frames, marks, ex = runner.run([(a, pa, at), (b, pb, None)])
        executed_frames.append(frames)
        problems.append(ex)
        start, h = marks[1]
        n = h.blend_frames
        speeds.append(window_speeds(robot, frames, start, n))
        _, k1, tr = full_trajectory(robot, lib, h.trajectory.name, h.trajectory.params)
        end = start + n - 1
        key_err = hand_err = None
        if h.transition in ("direct", "rrt") and end < frames.shape[0]:
            key_err = float(np.abs(frames[end, tr.channels] - tr.positions[k1]).max())
            q = frames[end].copy()
            want = q.copy()
            want[tr.channels] = tr.positions[k1]
            hand_err = float(np.linalg.norm(hand_positions_lr(robot, q[None])
                                            - hand_positions_lr(robot, want[None]), axis=2).max())
        records.append({"method": h.transition, "key_pose_error_rad": key_err,
                        "key_pose_hand_error_m": hand_err})

    planning = np.concatenate([np.array(ex.stats.planning_s) for ex in problems]) * 1e3
    methods: dict[str, int] = {}
    for ex in problems:
        for k, v in ex.stats.transitions.items():
            methods[k] = methods.get(k, 0) + v
    all_frames = np.vstack(executed_frames)
    t0 = time.perf_counter()
    fcl_collisions = int(sum(checker.fcl_collides(q) for q in all_frames))
    fcl_s = time.perf_counter() - t0
    key_errs = [r["key_pose_error_rad"] for r in records if r["key_pose_error_rad"] is not None]
    hand_errs = [r["key_pose_hand_error_m"] for r in records if r["key_pose_hand_error_m"] is not None]
    v = np.concatenate(speeds)
    out = {
        "trials_random": trials, "transitions": len(records),
        "planning_ms": {q: float(np.percentile(planning, p)) for q, p in
                        (("p50", 50), ("p95", 95), ("p99", 99), ("max", 100))},
        "methods": methods, "rrt_share": methods.get("rrt", 0) / max(1, sum(methods.values())),
        "failed": methods.get("failed", 0),
        "executed_frames": int(all_frames.shape[0]), "fcl_colliding_frames": fcl_collisions,
        "fcl_verify_s": fcl_s,
        "key_pose_error_rad_max": float(max(key_errs, default=0.0)),
        "key_pose_hand_error_m_max": float(max(hand_errs, default=0.0)),
        "hand_speed_connecting_m_s": {"mean": float(v.mean()), "sd": float(v.std())},
    }
    if study:
        off = TransitionPlanner(robot, checker, RATE_HZ, cfg.transition, avoid_self_collision=False)
        st = InterruptionStudy(robot, lib, planner, off, checker)
        case = st.collision_case()
        for side in ("avoidance_on", "avoidance_off"):   # the curves are for the plot
            case[side] = {k: v for k, v in case[side].items() if k not in ("hands_m", "colliding")}
        res = st.run(fcl=True)
        res["collision_case"] = case
        res["goals"] = study_goals(res)
        out["study_4_3"] = res
    if ompl:
        out["ompl"] = _compare_ompl(robot, checker, planner, rng)
    return out


def _compare_ompl(robot, checker, planner, rng, n_problems: int = 20, timeout_s: float = 2.0) -> dict:
    """Blocked start/goal pairs (the straight line collides), solved by our RRT and by OMPL's
    RRTConnect with the same state checker; planning-time ratio."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:
        return {"skipped": "ompl is not installed (pip install ompl)"}
    try:
        ou.setLogLevel(ou.LogLevel.LOG_NONE)
    except Exception:  # noqa: BLE001 - older bindings name it differently
        pass
    from ..motion.planning.rrt_capsules import CapsuleRRT

    from dataclasses import replace

    kernel = CapsuleRRT(checker)
    kernel.warm_up()
    search_cfg = replace(planner.config.rrt, smooth_iters=0)  # OMPL's solve() does not simplify
    ch = robot.part_indices("neck", "torso", "arm_l", "arm_r", "hand_l", "hand_r")
    planner.set_channels(ch)
    cols = planner.model_cols
    tol = planner.config.search_tolerance_m
    # OMPL checks states every `resolution * extent` rad along an edge; ours every tol metres
    # of surface travel. Match them: the joint step that moves the surface tol on average.
    reach = checker._reach_m[ch[cols]]
    u = rng.normal(size=(2000, cols.size))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    joint_step = float(np.mean(tol / (np.abs(u) @ reach)))
    ours_s, ompl_s, smoothed_s, solved_ours, solved_ompl = [], [], [], 0, 0
    arms = robot.part_indices("arm_l", "arm_r")
    problems = 0
    while problems < n_problems:
        qa, qb = robot.neutral.copy(), robot.neutral.copy()
        qa[arms] = rng.uniform(robot.lower[arms], robot.upper[arms])
        qb[arms] = rng.uniform(robot.lower[arms], robot.upper[arms])
        if checker.collides(qa) or checker.collides(qb) or checker.segment_collides(qa, qb, 0.02) is None:
            continue
        problems += 1
        space = planner._space(robot.neutral, qb[ch])
        template = robot.neutral.copy()
        template[ch] = qb[ch]
        t = time.perf_counter()
        res = kernel.plan(qa[ch][cols], qb[ch][cols], space.lower, space.upper, template, ch[cols],
                          search_cfg, tol, seed=problems, budget_s=timeout_s)
        ours_s.append(time.perf_counter() - t)
        solved_ours += res.path is not None
        t = time.perf_counter()
        kernel.plan(qa[ch][cols], qb[ch][cols], space.lower, space.upper, template, ch[cols],
                    planner.config.rrt, tol, seed=problems, budget_s=timeout_s)
        smoothed_s.append(time.perf_counter() - t)

        dim = cols.size
        sp = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        for j in range(dim):
            bounds.setLow(j, float(space.lower[j]))
            bounds.setHigh(j, float(space.upper[j]))
        sp.setBounds(bounds)
        ss = og.SimpleSetup(sp)
        def valid(state):
            q = np.array([state[j] for j in range(dim)])
            return bool(space.valid(q[None])[0])

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(joint_step / sp.getMaximumExtent())
        start, goal = sp.allocState(), sp.allocState()
        for j in range(dim):
            start[j] = float(qa[ch][cols][j])
            goal[j] = float(qb[ch][cols][j])
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(og.RRTConnect(si))
        t = time.perf_counter()
        solved = ss.solve(timeout_s)
        ompl_s.append(time.perf_counter() - t)
        solved_ompl += bool(solved)
    ours_ms = np.array(ours_s) * 1e3
    ompl_ms = np.array(ompl_s) * 1e3
    return {"problems": problems, "solved_ours": solved_ours, "solved_ompl": solved_ompl,
            "ours_ms": {"p50": float(np.median(ours_ms)), "max": float(ours_ms.max())},
            "ours_with_smoothing_ms": {"p50": float(np.median(smoothed_s) * 1e3),
                                       "max": float(np.max(smoothed_s) * 1e3)},
            "ompl_rrtconnect_ms": {"p50": float(np.median(ompl_ms)), "max": float(ompl_ms.max())},
            "median_ratio_ours_over_ompl": float(np.median(ours_ms) / np.median(ompl_ms)),
            "ompl_check_step_rad": joint_step,
            "note": "same start/goal pairs and state checker (numba capsules); OMPL checks states "
                    "every ompl_check_step_rad, the joint step that moves the surface "
                    "search_tolerance_m on average; both times are the search alone (OMPL's "
                    "solve() does not simplify); ours_with_smoothing adds SMOOTH shortcutting"}
