"""The gesture path compiles nothing on a request: its numba kernels are compiled (or loaded
from the on-disk cache) before the daemon is ready, even with a cold cache."""

import json
import subprocess
import sys
import time

import pytest

from conftest import REPO, RealDaemon, write_config

FIRST_REPLY_BOUND_S = 2.0     # a cold cache compiled POINT's key-pose IK in its first request: 11 s
FIRST_SETPOINT_BOUND_S = 1.0  # from the reply to the gesture playing on its layer
COLD_START_TIMEOUT_S = 600.0  # compiling every kernel: 30 s at load 3, 150 s at load 9 (2 cores)

# In a fresh interpreter (this session's other tests compile kernels too): after the daemon's
# warm-up, synthesising every gesture over its parameter range and planning a transition into
# each adds no signature to any of the package's numba kernels, i.e. compiles nothing.
_NOTHING_COMPILES_LATER = r"""
import json, sys
import numba
import numpy as np
from rmdb_runtime.config import load_config
from rmdb_runtime.daemon.planners import plan_request
from rmdb_runtime.daemon.warm_up import _request_to
from rmdb_runtime.errors import GestureError
from rmdb_runtime.motion.planning.transition import TransitionPlanner
from rmdb_runtime.motiondb.library import library_from_config
from rmdb_runtime.robot import load_description


def signatures():
    return {f"{name}.{k}": len(v.signatures) for name, m in list(sys.modules.items())
            if name.startswith("rmdb_runtime") for k, v in vars(m).items()
            if isinstance(v, numba.core.registry.CPUDispatcher)}


cfg = load_config(sys.argv[1])
robot = load_description(cfg.robot_description)
library = library_from_config(cfg, robot)
transition = TransitionPlanner(robot, library.checker, cfg.executor.rate_hz, cfg.transition)
library.warm_up()
before = signatures()
rng = np.random.default_rng(0)
for name in library.names():
    spec = library.info(name)["parameters"]
    for _ in range(4):
        params = {k: (round if k == "repeats" else float)(rng.uniform(p["min"], p["max"]))
                  for k, p in spec.items() if p.get("min") is not None and p.get("max") is not None}
        try:
            traj = library.synthesize(name, params)
        except GestureError:   # a self-colliding request is refused: that path ran too
            continue
        if traj.n_frames > 1:
            plan_request(transition, _request_to(robot.neutral.copy(), traj, cfg.executor.blend_frames))
after = signatures()
print(json.dumps({"kernels": len(before), "grew": {k: [before.get(k, 0), n] for k, n in after.items()
                                                   if n != before.get(k, 0)}}))
"""


def test_after_warm_up_no_gesture_request_compiles_a_kernel(tmp_path):
    cfg = write_config(tmp_path)
    out = subprocess.run([sys.executable, "-c", _NOTHING_COMPILES_LATER, str(cfg)], cwd=REPO,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["kernels"] > 10, result   # the package's kernels were found at all
    assert result["grew"] == {}, f"compiled inside a request: {result['grew']}"


@pytest.mark.realclock
def test_a_cold_numba_cache_daemon_answers_its_first_gesture_at_once(tmp_path):
    """A fresh install: an empty numba cache. Start-up compiles; the first POINT (the gesture
    with the key-pose IK) after ready is answered within FIRST_REPLY_BOUND_S and plays."""
    cache = tmp_path / "numba"
    cache.mkdir()
    d = RealDaemon(write_config(tmp_path), tmp_path, env={"NUMBA_CACHE_DIR": str(cache)},
                   start_timeout_s=COLD_START_TIMEOUT_S)
    try:
        t0 = time.monotonic()
        reply = d.request("gesture", {"name": "POINT"}, timeout_s=30)
        reply_s = time.monotonic() - t0
        assert reply["ok"], reply
        assert reply_s < FIRST_REPLY_BOUND_S, f"first gesture answered after {reply_s:.1f} s"
        while d.status()["executor"]["layers"]["gesture"] != "POINT":
            assert time.monotonic() - t0 < reply_s + FIRST_SETPOINT_BOUND_S, "POINT is not playing"
            time.sleep(0.01)
        d.alive()
        assert any(cache.rglob("retarget._ik_kernel-*.nbi")), "the IK was not compiled into this cache"
    finally:
        d.kill()
