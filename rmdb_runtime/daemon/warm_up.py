"""Warm-up of the charged paths before a scenario: a robot compiles its kernels before its
first visitor, so a virtual clock that charges compute (clock.VirtualClock) must not charge
numba's first-call compilation (or a cold cache's load) as the robot's thinking time."""

from __future__ import annotations

import time

import numpy as np

from ..interaction.rules import Context, Snapshot
from .planners import TransitionRequest, plan_request

WARM_UP_SENTENCE = "hello robot, where is the toilet"   # any words: the extractor compiles on it


async def warm_up_compute(rt) -> dict:
    """Run once, outside the charged clock, everything the charged paths compile on their first
    call: one synthesis per gesture at its default parameters (synthesis, key-pose and
    collision kernels), one plan, one keyword extraction, one rule round. Returns
    {"warm_up_s": wall seconds, "gestures": n}."""
    clock = rt.clock
    charging = getattr(clock, "charge_compute", False)
    if charging:
        clock.charge_compute = False
    t0 = time.perf_counter()
    try:
        trajs = rt.library.warm_up()
        transition = getattr(rt.executor.planner, "transition", None)
        traj = next((t for t in trajs if t.n_frames > 1), None)
        if transition is not None and traj is not None:
            plan_request(transition, _request_to(rt.executor.position.copy(), traj, rt.config.executor.blend_frames))
        keywords = rt.keywords(WARM_UP_SENTENCE)
        ctx = Context(event="utterance", keywords=dict(keywords), sentence=WARM_UP_SENTENCE,
                      speaker=None, people=(), now_s=clock.now(), kv=Snapshot({}),
                      locations=rt.config.rules.locations)
        await rt.rule_guard.select(rt.ruleset.rules(), ctx, clock)
    finally:
        if charging:
            clock.charge_compute = True
    return {"warm_up_s": time.perf_counter() - t0, "gestures": len(trajs)}


def _request_to(position: np.ndarray, traj, blend_frames: int) -> TransitionRequest:
    """A transition from `position` (a full frame) to `traj`'s first key pose over its channels."""
    ch = traj.channels
    key = traj.key_frames[0] if traj.key_frames else 0
    return TransitionRequest(position[ch].copy(), np.zeros(len(ch)), traj.positions, key, position,
                             None, blend_frames, 0, ch)
