"""PNG plots for `rmdb plot ...` (matplotlib, headless Agg backend)."""

from __future__ import annotations

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_transition(out_png, a: str = "FLEX_MUSCLE", b: str = "SPREAD_BOTH", at_s: float = 1.0,
                    config_path=None) -> dict:
    """Fig. 4.19: right- and left-hand speed through an interruption of A by B, ours against
    the direct-connection, linear-interpolation and plain Motion Graph baselines (4.3.2)."""
    from .atomic import atomic_open
    from .bench.transitions_bench import RATE_HZ, _baselines, _full_traj, _hands, _Trial
    from .config import load_config
    from .gesture_library import GestureLibrary
    from .motion.transition import TransitionPlanner
    from .robot import load_description
    from .robot.collision import SelfCollisionChecker

    cfg = load_config(config_path)
    robot = load_description(cfg.robot_description)
    checker = SelfCollisionChecker(robot)
    lib = GestureLibrary(robot, cfg.gestures_directory, RATE_HZ)
    planner = TransitionPlanner(robot, checker, RATE_HZ, cfg.transition)
    at = max(1, int(round(at_s * RATE_HZ)))
    frames, marks, ex = _Trial(robot, lib, planner).run([(a, {}, at), (b, {}, None)])
    start, h = marks[1]
    b_full, k1, _ = _full_traj(robot, lib, b, {})
    curves = {"proposed (" + str(h.transition) + ")": frames[max(0, start - 3):start + h.blend_frames + 6]}
    curves.update(_baselines(robot, frames[:start + 1], start - 1, b_full, k1, h.blend_frames))
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for side, ax in zip(("left", "right"), axes):
        j = 0 if side == "left" else 1
        for label, f in curves.items():
            hand = _hands(robot, f)[:, j]
            speed = np.linalg.norm(np.diff(hand, axis=0), axis=1) * RATE_HZ
            t = (np.arange(speed.size) - 3) / RATE_HZ
            ax.plot(t, speed, label=label, lw=2 if label.startswith("proposed") else 1)
        ax.axvline(0.0, color="k", lw=0.5, ls=":")
        ax.set_title(f"{side} hand: {a} -> {b} at {at / RATE_HZ:.2f} s")
        ax.set_xlabel("time from the interruption [s]")
    axes[0].set_ylabel("hand speed [m/s]")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    with atomic_open(out_png, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return {"out": str(out_png), "method": h.transition, "transition_frames": h.blend_frames}
