"""`rmdb bench startup`: a real daemon's start-up time and its first gesture's latency, with a
cold numba cache (a fresh install: an empty cache directory) and then warm (the same directory
again), `repeats` times. Start-up is from spawning `rmdb run` to the first answered ping (the
daemon answers only once ready); the first gesture's latency is to its reply and to its
playing on its layer (the executor sends its setpoints from then on)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..client import request
from ..errors import RmdbError
from ..experiments.harness import config_copy

START_TIMEOUT_S = 300.0    # a cold cache compiles every kernel: ~30 s on 2 loaded cores
REQUEST_TIMEOUT_S = 120.0  # a first gesture that compiles its kernels took 11 s
POLL_S = 0.01


def run(gesture: str = "POINT", repeats: int = 2) -> dict:
    """{"runs": [{"cache": cold|warm, "ready_s", "first_reply_s", "first_playing_s", "load_1min"}],
    "gesture": gesture}; each repeat starts from an empty cache directory."""
    runs = []
    with tempfile.TemporaryDirectory(prefix="rmdb-startup-") as tmp:
        for rep in range(repeats):
            cache = Path(tmp) / f"numba-{rep}"
            cache.mkdir()
            for state in ("cold", "warm"):
                work = Path(tmp) / f"run-{rep}-{state}"
                work.mkdir()
                runs.append({"cache": state, **_one_start(work, cache, gesture)})
    return {"gesture": gesture, "runs": runs}


def _one_start(work: Path, cache: Path, gesture: str) -> dict:
    cfg = config_copy(work)
    sock = work / "control.sock"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    t0 = time.monotonic()
    with open(work / "daemon.log", "w") as log:
        proc = subprocess.Popen([sys.executable, "-m", "rmdb_runtime.cli", "--config", str(cfg), "run"],
                                stderr=log, env=env)
    try:
        _wait_ready(sock, proc, t0, work / "daemon.log")
        ready_s = time.monotonic() - t0
        t1 = time.monotonic()
        reply = request(sock, "gesture", {"name": gesture}, timeout_s=REQUEST_TIMEOUT_S)
        reply_s = time.monotonic() - t1
        if not reply.get("ok"):
            raise RuntimeError(f"{gesture} refused: {reply}")
        layer = reply["result"]["layer"]
        while request(sock, "status", timeout_s=REQUEST_TIMEOUT_S)["result"]["executor"]["layers"][layer] != gesture:
            if time.monotonic() - t1 > REQUEST_TIMEOUT_S:
                raise RuntimeError(f"{gesture} never played on {layer}")
            time.sleep(POLL_S)
        playing_s = time.monotonic() - t1
    finally:
        proc.terminate()
        proc.wait(REQUEST_TIMEOUT_S)
    return {"ready_s": round(ready_s, 3), "first_reply_s": round(reply_s, 4),
            "first_playing_s": round(playing_s, 4), "load_1min": round(os.getloadavg()[0], 2)}


def _wait_ready(sock: Path, proc: subprocess.Popen, t0: float, log_path: Path) -> None:
    while True:
        if proc.poll() is not None or time.monotonic() - t0 > START_TIMEOUT_S:
            raise RuntimeError(f"daemon did not come up; see {log_path}")
        if sock.exists():
            try:
                if request(sock, "ping", timeout_s=1)["ok"]:
                    return
            except RmdbError:   # not listening yet
                pass
        time.sleep(POLL_S * 5)
