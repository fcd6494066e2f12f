"""Self-collision repair for retargeted captures (thesis 3.5.4's capsule model). People stand,
the robot sits: a standing subject's hanging arms pass through the seated robot's thighs (in
a bow above all). A colliding frame lifts the colliding arm's forearm off the lap, along one
fixed direction (shoulder pitch forward, elbow flexed), just as far as it takes to clear; the
lift is spread over neighbouring frames so it fades in and out, then everything is re-checked."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d

LIFT = {"shoulder_pitch": 1.0, "elbow": 0.6}   # direction of the lift, per radian of s
LIFT_STEP_RAD = 0.05
LIFT_MAX_RAD = 1.5
FADE_FRAMES = 6           # the lift is whole within this many frames of a colliding one, then fades


def _direction(robot, side: str) -> np.ndarray:
    d = np.zeros(len(robot.channels))
    for j, w in LIFT.items():
        d[robot.index(f"{j}_{side}")] = w
    return d


def lift_clear(robot, checker, q: np.ndarray) -> tuple[np.ndarray, bool]:
    """Frames (T, 42) -> (repaired frames, every frame collision-free)."""
    out = np.array(q, dtype=float, copy=True)
    steps = np.arange(LIFT_STEP_RAD, LIFT_MAX_RAD + 1e-9, LIFT_STEP_RAD)
    for side in "lrlrlr":       # a lift can uncover the other arm's contact, or a new one
        d = _direction(robot, side)
        arm = {n for n in checker.link_names if n.endswith(f"_{side}")}
        bad = np.flatnonzero(checker.collides_batch(out))
        if not bad.size:
            break
        s = np.zeros(len(out))
        for t in bad:
            if not any(c.link_a in arm or c.link_b in arm for c in checker.contacts(out[t])):
                continue
            trial = np.clip(out[t][None] + steps[:, None] * d[None], robot.lower, robot.upper)
            free = checker.first_free(trial)          # the smallest lift that clears
            s[t] = steps[free] if free >= 0 else LIFT_MAX_RAD
        # whole within FADE_FRAMES of a lifted frame, then a linear fade over as many again
        window = 2 * FADE_FRAMES + 1
        env = maximum_filter1d(s, window, mode="nearest")
        wide = maximum_filter1d(env, window, mode="nearest")
        smooth = np.convolve(np.pad(wide, FADE_FRAMES, mode="edge"), np.ones(window) / window, "valid")
        out = np.clip(out + np.maximum(env, smooth)[:, None] * d[None], robot.lower, robot.upper)
    return out, not checker.collides_batch(out).any()
