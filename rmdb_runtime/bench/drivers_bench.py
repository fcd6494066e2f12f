"""`rmdb bench drivers`: per backend, frames per second and write-call latency at 30 Hz
(paced on absolute deadlines) and unpaced; for self-collision, microseconds per full-pose
check by FCL and by the numba fast path, and their agreement on random poses."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from ..drivers import make_driver

from ..robot import DEFAULT_DESCRIPTION, load_description
from ..robot.collision import SelfCollisionChecker

RATE_HZ = 30.0


def _percentiles_us(samples) -> dict:
    a = np.asarray(samples) * 1e6
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}


def _bench_driver(driver, robot, seconds: float) -> dict:
    rng = np.random.default_rng(0)
    frames = rng.uniform(robot.lower, robot.upper, (256, robot.n_channels))
    lat = []
    period = 1.0 / RATE_HZ
    t0 = time.monotonic()
    k = 0
    while (now := time.monotonic()) - t0 < seconds:
        deadline = t0 + k * period
        if deadline > now:
            time.sleep(deadline - now)
        c = time.perf_counter()
        driver.write(frames[k % len(frames)])
        lat.append(time.perf_counter() - c)
        k += 1
    paced_s = time.monotonic() - t0
    n_unpaced, t1 = 0, time.perf_counter()
    while time.perf_counter() - t1 < 0.5:
        driver.write(frames[n_unpaced % len(frames)])
        n_unpaced += 1
    unpaced_s = time.perf_counter() - t1
    h = driver.health()
    return {"frames": k, "frames_per_s": k / paced_s, "write_latency_us": _percentiles_us(lat),
            "unpaced_frames_per_s": n_unpaced / unpaced_s, "dropped": h.frames_dropped,
            "errors": h.errors}


class _Drain(threading.Thread):
    """Reads the far end so buffers never fill (a real controller would)."""

    def __init__(self, read):
        super().__init__(daemon=True)
        self.read, self.stop, self.bytes = read, threading.Event(), 0

    def run(self):
        while not self.stop.is_set():
            try:
                self.bytes += self.read()
            except Exception:  # noqa: BLE001 - the far end closed
                return


def run(seconds: float = 3.0) -> dict:
    robot = load_description(DEFAULT_DESCRIPTION)
    out: dict = {"rate_hz": RATE_HZ, "seconds_per_backend": seconds, "backends": {}}

    d = make_driver("mock", robot, {})
    d.open()
    d.write(robot.neutral)  # compile the physics kernel outside the timing
    out["backends"]["mock"] = _bench_driver(d, robot, seconds)
    d.close()

    import can

    peer = can.Bus(interface="virtual", channel="rmdb-bench")
    d = make_driver("can", robot, {"interface": "virtual", "channel": "rmdb-bench"})
    d.open()
    drain = _Drain(lambda: 1 if peer.recv(timeout=0.05) is not None else 0)
    drain.start()
    out["backends"]["can_virtual"] = _bench_driver(d, robot, seconds)
    drain.stop.set()
    drain.join()
    d.close()
    peer.shutdown()
    out["backends"]["can_virtual"]["can_messages_per_frame"] = 7

    d = make_driver("serial", robot, {"url": "loop://"})
    d.open()
    drain = _Drain(lambda: len(d.port.read(4096)) if d.port else 0)
    drain.start()
    out["backends"]["serial_loop"] = _bench_driver(d, robot, seconds)
    drain.stop.set()
    drain.join()
    d.close()

    if shutil.which("socat"):
        out["backends"]["serial_pty"] = _bench_pty(robot, seconds)
    else:
        out["backends"]["serial_pty"] = {"skipped": "socat not installed"}

    out["collision"] = _bench_collision(robot)
    return out


def _bench_pty(robot, seconds: float) -> dict:
    import serial

    tmp = Path(tempfile.mkdtemp(prefix="rmdb-bench-"))
    a, b = tmp / "a", tmp / "b"
    proc = subprocess.Popen(["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"],
                            stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            if a.exists() and b.exists():
                break
            time.sleep(0.02)
        far = serial.Serial(str(b), timeout=0.05)
        d = make_driver("serial", robot, {"url": str(a), "baudrate": 1000000})
        d.open()
        drain = _Drain(lambda: len(far.read(4096)))
        drain.start()
        result = _bench_driver(d, robot, seconds)
        drain.stop.set()
        drain.join()
        d.close()
        far.close()
        result["bytes_received"] = drain.bytes
        return result
    finally:
        proc.terminate()
        proc.wait()
        shutil.rmtree(tmp, ignore_errors=True)


def _bench_collision(robot, n_poses: int = 2000) -> dict:
    checker = SelfCollisionChecker(robot)
    checker.warm_up()
    rng = np.random.default_rng(1)
    poses = rng.uniform(robot.lower, robot.upper, (n_poses, robot.n_channels))
    t = time.perf_counter()
    fast = np.array([checker.collides(q) for q in poses])
    fast_with_fk_us = (time.perf_counter() - t) / n_poses * 1e6

    t = time.perf_counter()
    batch = checker.collides_batch(poses)
    batch_us = (time.perf_counter() - t) / n_poses * 1e6

    t = time.perf_counter()
    ref = np.array([checker.fcl_collides(q) for q in poses])
    fcl_us = (time.perf_counter() - t) / n_poses * 1e6
    return {
        "poses": n_poses, "checked_pairs": int(checker.pairs.shape[0]),
        "colliding_share": float(ref.mean()),
        "agree": int(np.count_nonzero(fast == ref)), "disagree": int(np.count_nonzero(fast != ref)),
        "batch_agrees_with_single": bool(np.array_equal(batch, fast)),
        # per full-pose check, forward kinematics included; "single" is one Python call per pose
        "us_per_pose": {"fcl": fcl_us, "fast_single": fast_with_fk_us, "fast_batched": batch_us},
        "speedup_fast_batched_vs_fcl": fcl_us / batch_us,
        "cpu_count": os.cpu_count(),
    }
