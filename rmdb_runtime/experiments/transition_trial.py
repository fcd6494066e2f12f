"""Interruption trials on the virtual-clock executor (thesis 4.3.2): the frames played through
a transition, and the direct, linear and Motion Graph connections it is compared with; what
`rmdb bench transitions` measures and `rmdb plot transition` draws."""

from __future__ import annotations

import asyncio

import numpy as np

from ..clock import VirtualClock
from ..daemon.executor import Executor
from ..daemon.planners import InlinePlanner
from ..drivers import make_driver
from ..motion.blend import motion_graph_blend
from ..robot.kinematics import marker_positions

RATE_HZ = 30.0


def hand_positions_lr(robot, frames):
    """(N, 2, 3) positions of the left and right hands for (N, 42) frames."""
    names = [m[0] for m in robot.markers]
    pos = marker_positions(robot, frames)
    return pos[:, [names.index("hand_l"), names.index("hand_r")]]


class InterruptionTrial:
    """Gestures played on the virtual-clock executor, each interrupted by the next at a tick."""

    def __init__(self, robot, lib, planner):
        self.robot, self.lib, self.planner = robot, lib, planner
        self.body = robot.part_indices("neck", "torso", "arm_l", "arm_r", "hand_l", "hand_r")

    def run(self, steps):
        """steps: [(gesture, params, tick to interrupt at or None for the last)]"""

        async def main():
            clock = VirtualClock()
            driver = make_driver("mock", self.robot, {}, clock=clock)
            driver.open()
            ex = Executor(self.robot, driver, clock, _cfg(), InlinePlanner(self.planner))
            frames, marks = [], []
            for name, params, at in steps:
                h = ex.play(self.lib.synthesize(name, params))
                marks.append((len(frames), h))
                n = at if at is not None else h.blend_frames + 45
                frames += [ex.tick() for _ in range(n)]
            return np.array(frames), marks, ex

        return asyncio.run(main())


def _cfg():
    from ..config import ExecutorConfig

    return ExecutorConfig(planner="inline")


def baseline_connections(robot, a_full, i, b_full, k1, n_trans, m=10):
    """Frames around the switch for the three comparison connections of thesis 4.3.2."""
    pre = a_full[max(0, i - 3):i + 1]
    direct = np.vstack([pre, b_full[k1:k1 + 6]])
    s = np.linspace(0, 1, n_trans + 1)[1:, None]
    linear = np.vstack([pre, a_full[i] + s * (b_full[k1] - a_full[i]), b_full[k1 + 1:k1 + 6]])
    a_next = a_full[i + 1:i + 1 + m]
    if a_next.shape[0] < m:
        a_next = np.vstack([a_next, np.repeat(a_full[-1:], m - a_next.shape[0], axis=0)])
    mg = np.vstack([pre, motion_graph_blend(a_next, b_full[:m]), b_full[m:m + 6]])
    return {"direct": direct, "linear": linear, "motion_graph": mg}


def full_trajectory(robot, lib, name, params):
    tr = lib.synthesize(name, params)
    f = np.tile(robot.neutral, (tr.n_frames, 1))
    f[:, tr.channels] = tr.positions
    return f, (tr.key_frames[0] if tr.key_frames else 0), tr
