"""`rmdb bench index-scaling`: the persistent index against capture hours.

The MSRC-12 captures, then replicated 2x, 4x, 8x by time-shifted copies (copy c of a file is
its frames rotated by c x SHIFT_S, the timestamps kept in order: different bytes, so every copy
is loaded and its features extracted, none is a cache hit). Per size: a cold build (fresh
feature cache, `jobs` worker processes) with its wall and CPU time, the index's size on disk,
and, in a fresh query process, the first query (numba's start-up included), the p50 / p95 of
the next ones (wall, and CPU time: on a shared machine the wall time is mostly waiting for a
core) and the process's resident memory (VmRSS after the queries, VmHWM its peak, and
VmRSS split into anonymous memory and mapped files: numpy's, numba's and LLVM's libraries are
most of the latter), with the load average as the queries started.
Replicated data lives in a temporary directory and is removed afterwards.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHIFT_S = 1.23
RATE_HZ = 30.0
QUERIES = 21          # the first is reported apart (start-up); p50 / p95 over the other 20


def replicate(src: Path, out: Path, factor: int) -> int:
    """Write `factor` copies of every Kinect CSV in `src` into `out` -> bytes written."""
    out.mkdir(parents=True, exist_ok=True)
    total = 0
    for csv in sorted(src.glob("*.csv")):
        lines = [ln for ln in csv.read_text().splitlines() if ln.strip()]
        stamps = [ln.split(None, 1)[0] for ln in lines]
        bodies = [ln.split(None, 1)[1] if " " in ln else "" for ln in lines]
        for c in range(factor):
            k = (int(round(c * SHIFT_S * RATE_HZ)) % len(lines)) if lines else 0
            rotated = bodies[k:] + bodies[:k]
            text = "\n".join(f"{t} {b}" for t, b in zip(stamps, rotated)) + "\n"
            dst = out / f"{csv.stem}_copy{c}.csv"
            dst.write_text(text)
            total += len(text)
    return total


_QUERY_SCRIPT = r"""
import json, sys, time
import numpy as np
from rmdb_runtime.motiondb.index import open_index
from rmdb_runtime.motion.mocap.load import load_capture
index, files, n = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3])
pi = open_index(index)
feats = []
for k in range(n):
    seq = load_capture(files[k % len(files)], "kinect")
    a = (37 * k) % max(1, seq.n_frames - 90)
    feats.append(pi.index.query_features(seq, a, a + 60 + (k % 3) * 15))
ms, cpu = [], []
for q in feats:
    t, c = time.perf_counter(), time.process_time()
    pi.query(q, top=10)
    ms.append(1e3 * (time.perf_counter() - t))
    cpu.append(1e3 * (time.process_time() - c))
status = dict(line.split(":", 1) for line in open("/proc/self/status") if ":" in line)
kb = lambda key: int(status[key].split()[0])
print(json.dumps({"first_ms": ms[0], "p50_ms": float(np.percentile(ms[1:], 50)),
                  "p95_ms": float(np.percentile(ms[1:], 95)),
                  "cpu_p50_ms": float(np.percentile(cpu[1:], 50)), "rss_mb": kb("VmRSS") / 1024,
                  "peak_rss_mb": kb("VmHWM") / 1024, "rss_anon_mb": kb("RssAnon") / 1024,
                  "rss_file_mb": kb("RssFile") / 1024}))
"""


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run(data: str | Path, factors=(1, 2, 4, 8), jobs: int = 2, keep: str | None = None) -> dict:
    src = Path(data)
    if not src.is_dir() or not any(src.glob("*.csv")):
        raise FileNotFoundError(f"{src}: no Kinect CSV captures to replicate")
    root = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="rmdb-index-scaling-"))
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    rows = []
    try:
        for factor in factors:
            data_dir, index_dir = root / f"data-{factor}x", root / f"index-{factor}x"
            shutil.rmtree(data_dir, ignore_errors=True)
            shutil.rmtree(index_dir, ignore_errors=True)
            replicate(src, data_dir, factor)
            cpu0, t0 = _cpu_s(), time.perf_counter()
            out = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "db", "index", "--data",
                                  f"kinect:{data_dir}", "--out", str(index_dir), "--jobs", str(jobs), "--json", "-"],
                                 capture_output=True, text=True, env=env, check=True)
            wall, cpu = time.perf_counter() - t0, _cpu_s() - cpu0
            built = json.loads(out.stdout)
            files = [str(p) for p in sorted(data_dir.glob("*_copy0.csv"))[:7]]
            load = os.getloadavg()[0]
            q = subprocess.run([sys.executable, "-c", _QUERY_SCRIPT, str(index_dir), json.dumps(files), str(QUERIES)],
                               capture_output=True, text=True, env=env, check=True)
            rows.append({"factor": factor, "hours": built["hours"], "frames": built["frames"],
                         "recordings": built["recordings"], "build_wall_s": wall, "build_cpu_s": cpu,
                         "build_frames_per_wall_s": built["frames"] / wall,
                         "build_frames_per_cpu_s": built["frames"] / built["cpu_s"],
                         "build_cpu_s_features_and_index": built["cpu_s"],
                         "index_mb": built["bytes"]["query_arrays"] / 2 ** 20,
                         "feature_cache_mb": built["bytes"]["feature_cache"] / 2 ** 20,
                         **{f"query_{k}": v for k, v in json.loads(q.stdout).items()}, "query_load_1min": load})
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
            if not keep:
                shutil.rmtree(data_dir, ignore_errors=True)
                shutil.rmtree(index_dir, ignore_errors=True)
    finally:
        if not keep:
            shutil.rmtree(root, ignore_errors=True)
    return {"data": str(src), "replication": f"copies of every file, copy c rotated by c x {SHIFT_S} s",
            "jobs": jobs, "cores": os.cpu_count(), "load_average_1min": os.getloadavg()[0], "sizes": rows}
