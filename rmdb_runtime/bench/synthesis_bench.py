"""`rmdb bench synthesis`: time to synthesise one gesture from the motion database (eq. 3.10
over all its aligned examples), per gesture, at random parameters inside the examples' range."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..motion.database import load_database
from ..motion.synthesis import ExampleSet

DEFAULT_DB = Path(__file__).resolve().parents[2] / "database" / "motion"
MODEL_DOF = 26


def run(directory=None, repeats: int = 200, seed: int = 0) -> dict:
    db = load_database(directory or DEFAULT_DB)
    rng = np.random.default_rng(seed)
    rows = {}
    for name, e in db.items():
        params = e.params if e.params.size else np.zeros((e.n_examples, 1))
        names = e.param_names or ("none",)
        ex = ExampleSet(name, np.arange(len(e.channels)), e.frames, e.key_frame, params, names,
                        params.min(axis=0), params.max(axis=0))
        targets = rng.uniform(params.min(axis=0), params.max(axis=0), (repeats, params.shape[1]))
        ex.synthesize(targets[0])                            # first call builds the spacing cache
        t = []
        for p in targets:
            t0 = time.perf_counter()
            ex.synthesize(p)
            t.append(time.perf_counter() - t0)
        ms = np.array(t) * 1e3
        # the same blend over all 26 model joints (the yardstick), channels padded
        full = np.zeros(e.frames.shape[:2] + (MODEL_DOF,))
        full[:, :, :min(MODEL_DOF, len(e.channels))] = e.frames[:, :, :MODEL_DOF]
        ex26 = ExampleSet(name, np.arange(MODEL_DOF), full, e.key_frame, params, names,
                          params.min(axis=0), params.max(axis=0))
        ex26.synthesize(targets[0])
        t26 = []
        for p in targets:
            t0 = time.perf_counter()
            ex26.synthesize(p)
            t26.append(time.perf_counter() - t0)
        ms26 = np.array(t26) * 1e3
        rows[name] = {"examples": e.n_examples, "frames": int(e.frames.shape[1]), "channels": len(e.channels),
                      "ms_p50": float(np.percentile(ms, 50)), "ms_p99": float(np.percentile(ms, 99)),
                      "ms_p99_26dof": float(np.percentile(ms26, 99))}
    worst = max(max(r["ms_p99"], r["ms_p99_26dof"]) for r in rows.values())
    return {"gestures": rows, "worst_p99_ms": worst, "goal_under_2ms": worst < 2.0}
