"""The interruption study of thesis 4.3 on the virtual-clock executor.

4.3.1 (Fig. 4.17): one collision case, played with self-collision avoidance on and off.
    BYEBYE interrupted at 50 ticks (1.67 s) by THINK: the direct quintic puts the palms through
    each other 0.4 s after the switch (the thesis reports its collision "at about 0.4 s");
    with avoidance the planner takes the RRT.

4.3.2 (Fig. 4.18, 4.21): SHAKE_BOTH -> FLEX_MUSCLE -> SPREAD_BOTH, each interrupted by the next,
    the transition points moved at 0.33 s (10 ticks) within each motion; 264 trials. The
    thesis gives no gesture lengths; 264 = n1 x n2 points at 0.33 s needs longer gestures than
    ours. Ours: SHAKE_BOTH 3.87 s gives 11 points (t1 = 0.33 ... 3.67 s), FLEX_MUSCLE (played at
    speed 0.8, 3.5 s, so that its last point still interrupts it after the incoming transition)
    8 points (t2 = 0.33 ... 2.67 s after its request): 88 pairs at 0.33 s. The 0.33 s grid is run
    at three phases, shifted 0, 0.1 and 0.2 s earlier (0, 3, 6 ticks): 3 x 88 = 264 trials, each
    grid at the thesis' spacing.

    For every trial the same interruptions are connected four ways: ours (the executor's
    planned transition), Direct Connection (jump to B's key pose), Linear Interpolation
    (straight joint-space line to B's key pose over m = 10 frames) and Motion Graph (eq. 3.11
    over m = 10 frames from A's continuation into B's start, however far apart): the thesis'
    baselines connect "at an interruption time", over the blend's m frames. A fifth row,
    `linear_ours_duration`, stretches the line over as many frames as ours took (a stricter
    baseline than the thesis': constant speed over the same time has the lower speed SD, and
    it is reported, not ranked). The figure of
    Fig. 4.21: mean and SD of hand speed (both hands, m/s) over the connecting frames and
    `CONTEXT_FRAMES` frames before and after, pooled over the trials.
"""

from __future__ import annotations

import numpy as np

from ..motion.blend import motion_graph_blend
from .transition_trial import RATE_HZ, InterruptionTrial, full_trajectory, hand_positions_lr

SEQUENCE = (("SHAKE_BOTH", {}), ("FLEX_MUSCLE", {"speed": 0.8}), ("SPREAD_BOTH", {}))
SPACING_TICKS = 10          # 0.33 s at 30 Hz
GRID_POINTS = (11, 8)       # transition points in SHAKE_BOTH, in FLEX_MUSCLE
PHASE_TICKS = (0, 3, 6)     # the three interleaved 0.33 s grids
CONTEXT_FRAMES = 3          # "the frames of the connecting area and its few back and front"
BLEND_FRAMES = 10           # m of the Motion Graph baseline (the executor's blend_frames)
COLLISION_CASE = ("BYEBYE", 50, "THINK")
METHODS = ("ours", "direct", "linear", "motion_graph")   # the thesis' four, ranked
EXTRA = ("linear_ours_duration",)


def study_grid() -> list[tuple[int, int]]:
    """(t1, t2): ticks from SHAKE_BOTH's request to FLEX_MUSCLE's, and from that to
    SPREAD_BOTH's; 3 phases x 11 x 8 = 264."""
    n1, n2 = GRID_POINTS
    return [(SPACING_TICKS * j1 - p, SPACING_TICKS * j2 - p) for p in PHASE_TICKS
            for j1 in range(1, n1 + 1) for j2 in range(1, n2 + 1)]


def hand_speeds(robot, frames: np.ndarray) -> np.ndarray:
    """(N-1, 2) speed of the left and right hand between consecutive frames, m/s."""
    h = hand_positions_lr(robot, frames)
    return np.linalg.norm(np.diff(h, axis=0), axis=2) * RATE_HZ


def window_speeds(robot, frames: np.ndarray, switch: int, n_connect: int) -> np.ndarray:
    """Hand speeds over the connecting frames frames[switch : switch + n_connect] and
    CONTEXT_FRAMES steps either side (the step into the first connecting frame included)."""
    a = max(0, switch - 1 - CONTEXT_FRAMES)
    b = min(frames.shape[0], switch + n_connect + CONTEXT_FRAMES)
    return hand_speeds(robot, frames[a:b]).ravel()


def connection(method: str, last: np.ndarray, a_next: np.ndarray, b_full: np.ndarray, key: int,
               n_linear: int) -> tuple[np.ndarray, np.ndarray]:
    """(connecting frames, B's frames after them) for a baseline of thesis 4.3.2, from the last
    frame played of A (`last`) and A's continuation (`a_next`, for the Motion Graph)."""
    if method == "direct":
        return b_full[:0], b_full[key:]
    if method in ("linear", "linear_ours_duration"):
        n_linear = BLEND_FRAMES if method == "linear" else n_linear
        s = (np.arange(1, n_linear + 1) / n_linear)[:, None]
        return last[None] + s * (b_full[key] - last)[None], b_full[key + 1:]
    if method == "motion_graph":
        m = min(BLEND_FRAMES, b_full.shape[0])
        a = a_next[:m]
        if a.shape[0] < m:
            a = np.vstack([a, np.repeat((a[-1:] if a.shape[0] else last[None]), m - a.shape[0], axis=0)])
        return motion_graph_blend(a, b_full[:m]), b_full[m:]
    raise ValueError(f"unknown connection method {method!r}")


def baseline_sequence(method, prefix, a_next, targets, gaps, ours_lengths):
    """The whole played sequence with every interruption connected by `method`.

    prefix: frames played before the first interruption; a_next: the first motion's
    continuation; targets: [(b_full, key)] of the following motions; gaps: ticks between
    consecutive requests; ours_lengths: ours' transition lengths (the linear baseline's).
    Returns (frames, [(switch index, connecting frames)])."""
    played = prefix
    windows = []
    cont = a_next
    for i, (b_full, key) in enumerate(targets):
        conn, rest = connection(method, played[-1], cont, b_full, key, max(1, ours_lengths[i]))
        after = np.vstack([conn, rest]) if rest.shape[0] else conn
        windows.append((played.shape[0], conn.shape[0]))
        if i + 1 < len(targets):
            gap = gaps[i]
            if after.shape[0] < gap + BLEND_FRAMES:   # B ended: it holds its last frame
                after = np.vstack([after, np.repeat(after[-1:], gap + BLEND_FRAMES - after.shape[0], axis=0)])
            played, cont = np.vstack([played, after[:gap]]), after[gap:]
        else:
            played = np.vstack([played, after])
    return played, windows


def _summary(speeds: list[np.ndarray]) -> dict:
    v = np.concatenate(speeds) if speeds else np.zeros(0)
    return {"mean_m_s": float(v.mean()) if v.size else 0.0, "sd_m_s": float(v.std()) if v.size else 0.0,
            "frames": int(v.size // 2)}


class InterruptionStudy:
    """Runs 4.3.1 and 4.3.2 on a library with a TransitionPlanner (avoidance on) and its
    avoidance-off twin."""

    def __init__(self, robot, lib, planner, planner_no_avoidance, checker):
        self.robot, self.lib, self.checker = robot, lib, checker
        self.on = InterruptionTrial(robot, lib, planner)
        self.off = InterruptionTrial(robot, lib, planner_no_avoidance)

    # ---- 4.3.1 -------------------------------------------------------------------------------
    def collision_case(self) -> dict:
        """Fig. 4.17: the case played with avoidance on and off: colliding frames, the first
        collision after the switch, and both hands' positions and speeds for the plot."""
        a, at, b = COLLISION_CASE
        out = {"case": {"from": a, "at_s": at / RATE_HZ, "to": b}}
        for label, trial in (("avoidance_on", self.on), ("avoidance_off", self.off)):
            frames, marks, _ = trial.run([(a, {}, at), (b, {}, None)])
            switch, h = marks[1]
            hits = self.checker.collides_batch(frames)
            after = np.flatnonzero(hits[switch:])
            out[label] = {
                "method": h.transition, "transition_frames": h.blend_frames,
                "colliding_frames": int(hits.sum()),
                "first_collision_after_switch_s": float(after[0] / RATE_HZ) if after.size else None,
                "switch_frame": int(switch),
                "hands_m": hand_positions_lr(self.robot, frames).round(5).tolist(),
                "colliding": np.flatnonzero(hits).tolist(),
            }
        return out

    # ---- 4.3.2 -------------------------------------------------------------------------------
    def run(self, grid=None, fcl: bool = False, avoidance_off: bool = True) -> dict:
        grid = study_grid() if grid is None else grid
        (n_a, p_a), (n_b, p_b), (n_c, p_c) = SEQUENCE
        targets = [full_trajectory(self.robot, self.lib, n, p)[:2] for n, p in ((n_b, p_b), (n_c, p_c))]
        solo, _, _ = self.on.run([(n_a, p_a, max(t1 for t1, _ in grid) + BLEND_FRAMES + 1)])
        speeds = {m: [[], []] for m in METHODS + EXTRA}
        colliding = {m: 0 for m in METHODS + EXTRA}
        colliding_off, methods, fcl_colliding, trials, executed = 0, {}, 0, [], 0
        for t1, t2 in grid:
            steps = [(n_a, p_a, t1), (n_b, p_b, t2), (n_c, p_c, None)]
            frames, marks, _ = self.on.run(steps)
            executed += frames.shape[0]
            colliding["ours"] += int(self.checker.collides_batch(frames).sum())
            if fcl:
                fcl_colliding += int(sum(self.checker.fcl_collides(q) for q in frames))
            lengths = []
            for k, (switch, h) in enumerate(marks[1:]):
                methods[h.transition] = methods.get(h.transition, 0) + 1
                lengths.append(h.blend_frames)
                speeds["ours"][k].append(window_speeds(self.robot, frames, switch, h.blend_frames))
            if avoidance_off:
                off, _, _ = self.off.run(steps)
                colliding_off += int(self.checker.collides_batch(off).sum())
            if not np.array_equal(frames[:t1], solo[:t1]):  # the baselines share ours' prefix
                raise RuntimeError("the virtual-clock executor played the same gesture two ways")
            for m in METHODS[1:] + EXTRA:
                seq, windows = baseline_sequence(m, solo[:t1], solo[t1:], targets, [t2], lengths)
                colliding[m] += int(self.checker.collides_batch(seq).sum())
                for k, (switch, n) in enumerate(windows):
                    speeds[m][k].append(window_speeds(self.robot, seq, switch, n))
            trials.append({"t1_s": t1 / RATE_HZ, "t2_s": t2 / RATE_HZ,
                           "methods": [h.transition for _, h in marks[1:]]})
        table = {m: {"transition_1": _summary(speeds[m][0]), "transition_2": _summary(speeds[m][1]),
                     "both": _summary(speeds[m][0] + speeds[m][1]), "colliding_frames": colliding[m]}
                 for m in METHODS + EXTRA}
        order_mean = sorted(METHODS, key=lambda m: table[m]["both"]["mean_m_s"])
        order_sd = sorted(METHODS, key=lambda m: table[m]["both"]["sd_m_s"])
        out = {
            "trials": len(grid), "sequence": [[n, p] for n, p in SEQUENCE],
            "spacing_s": SPACING_TICKS / RATE_HZ, "phases_s": [p / RATE_HZ for p in PHASE_TICKS],
            "grid_points": list(GRID_POINTS), "executed_frames": executed,
            "ours_methods": methods, "hand_speed": table,
            "lowest_mean": order_mean[0], "lowest_sd": order_sd[0],
            "colliding_frames_avoidance_on": colliding["ours"],
        }
        if avoidance_off:
            out["colliding_frames_avoidance_off"] = colliding_off
        if fcl:
            out["fcl_colliding_frames_ours"] = fcl_colliding
        return out


def make_study(config_path=None) -> InterruptionStudy:
    """The study on the shipped (or given) configuration's robot, library and planner."""
    from ..motion.planning.transition import TransitionPlanner

    cfg, robot, checker, lib, on = load_trial_parts(config_path)
    off = TransitionPlanner(robot, checker, RATE_HZ, cfg.transition, avoid_self_collision=False)
    return InterruptionStudy(robot, lib, on, off, checker)


def load_trial_parts(config_path=None):
    """(config, robot, its warmed-up self-collision checker, gesture library, transition
    planner with avoidance on) of the shipped (or given) configuration, at RATE_HZ."""
    from ..config import load_config
    from ..motion.planning.transition import TransitionPlanner
    from ..motiondb.library import library_from_config
    from ..robot import load_description
    from ..robot.collision import SelfCollisionChecker

    cfg = load_config(config_path)
    robot = load_description(cfg.robot_description)
    checker = SelfCollisionChecker(robot)
    checker.warm_up()
    lib = library_from_config(cfg, robot, RATE_HZ)
    return cfg, robot, checker, lib, TransitionPlanner(robot, checker, RATE_HZ, cfg.transition)


def study_goals(res: dict) -> dict:
    """Issue 18's goals for 4.3 on a run() result that carries its collision_case."""
    case = res["collision_case"]
    return {
        "no_colliding_frame_with_avoidance": res["colliding_frames_avoidance_on"] == 0
        and case["avoidance_on"]["colliding_frames"] == 0,
        "collision_case_collides_without_avoidance": case["avoidance_off"]["colliding_frames"] > 0,
        "ours_lowest_mean_hand_speed": res["lowest_mean"] == "ours",
        "ours_lowest_hand_speed_sd": res["lowest_sd"] == "ours",
    }


def run_study(config_path=None, fcl: bool = False, grid=None) -> dict:
    """4.3.1 and 4.3.2 with the goals checked (the collision case keeps its curves)."""
    study = make_study(config_path)
    res = study.run(grid=grid, fcl=fcl)
    res["collision_case"] = study.collision_case()
    res["goals"] = study_goals(res)
    return res
