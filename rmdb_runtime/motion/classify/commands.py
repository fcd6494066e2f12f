"""`rmdb db evaluate|query|codebook` and `rmdb plot scalogram|histogram`: thin glue between the
command line and the classification pipeline."""

from __future__ import annotations

import re
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ...errors import RmdbError
from ...progress import Progress
from ..mocap.load import LoadOptions, load_capture, load_directory, parse_source
from .evaluation import evaluate, load_msrc12
from .features import FeatureConfig, movement_spectra
from .retrieval import METHODS, MotionIndex, RetrievalConfig

_RANGE = re.compile(r"^p(\d+)-p?(\d+)$", re.IGNORECASE)


def parse_persons(text: str | None) -> list[str] | None:
    """'p01,p03-p05' -> ['p01', 'p03', 'p04', 'p05']."""
    if not text:
        return None
    out = []
    for part in text.split(","):
        part = part.strip()
        m = _RANGE.match(part)
        if m:
            a, b = int(m.group(1)), int(m.group(2))
            width = len(m.group(1))
            out.extend(f"p{k:0{width}d}" for k in range(a, b + 1))
        elif re.fullmatch(r"p\d+", part, re.IGNORECASE):
            out.append(part.lower())
        else:
            raise RmdbError(f"--persons: {part!r} is not a person id like p01 or a range like p03-p05")
    return out


def parse_methods(text: str | None) -> list[str]:
    if not text or text == "all":
        return list(METHODS)
    methods = [m.strip() for m in text.split(",")]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise RmdbError(f"--method: unknown {bad}; one of {', '.join(METHODS)} (comma-separated) or all")
    return methods


def parse_query(text: str) -> tuple[str, Path, float | None, float | None]:
    """'bvh:FILE@1.5-3.0' -> ('bvh', FILE, 1.5, 3.0); the time range is optional."""
    span = None
    m = re.search(r"@([0-9.]+)-([0-9.]+)$", text)
    if m:
        span = (float(m.group(1)), float(m.group(2)))
        text = text[:m.start()]
        if span[1] <= span[0]:
            raise RmdbError(f"--query: the span end {span[1]} s must be after its start {span[0]} s")
    fmt, path = parse_source(text)
    if fmt == "msrc12":
        fmt = "kinect"
    return fmt, path, (span[0] if span else None), (span[1] if span else None)


def _progress(label: str) -> Progress:
    return Progress(label)


def cmd_evaluate(data: str, persons: str | None, method: str | None, per_gesture: int, seed: int,
                 refine: bool = True, k_m: int | None = None, k_a: int | None = None,
                 levels: int | None = None, expand: int | None = None,
                 protocol: str = "leave-one-person-out") -> dict:
    fmt, directory = parse_source(data)
    if fmt != "msrc12":
        raise RmdbError(f"--data: evaluation needs tagged recordings, msrc12:DIR (got {fmt}:)")
    t0 = time.perf_counter()
    recs, skipped = load_msrc12(directory, parse_persons(persons), progress=_progress("load"))
    load_s = time.perf_counter() - t0
    if protocol == "leave-one-person-out" and len({r.person for r in recs}) < 2:
        raise RmdbError(f"{directory}: leave-one-person-out needs recordings of two or more persons")
    cfg = replace(RetrievalConfig(), seed=seed, refine=refine)
    for key, value in (("k_m", k_m), ("k_a", k_a), ("levels", levels), ("expand", expand)):
        if value is not None:
            if value < (0 if key in ("levels", "expand") else 1):
                raise RmdbError(f"--{key.replace('_', '-')}: {value} is out of range")
            cfg = replace(cfg, **{key: value})
    result = evaluate(recs, parse_methods(method), per_gesture, seed, cfg, progress_factory=_progress,
                      protocol=protocol)
    result["load_s"] = load_s
    result["skipped"] = [{"file": f, "reason": r} for f, r in skipped]
    result["data"] = str(directory)
    result["config"] = {"k_m": cfg.k_m, "k_a": cfg.k_a, "k_p": cfg.k_p, "levels": cfg.levels,
                        "window_s": list(cfg.window_s), "shift_s": cfg.shift_s, "refine": cfg.refine,
                        "expand": cfg.expand}
    return result


def _load_data(data: str, opts: LoadOptions):
    fmt, path = parse_source(data)
    if path.is_dir():
        if fmt == "msrc12":
            recs, skipped = load_msrc12(path, opts=opts, progress=_progress("load"))
            return [r.seq for r in recs], [r.gesture for r in recs], [list(r.tags) for r in recs], skipped
        loaded = load_directory(path, fmt, opts, progress=_progress("load"))
        return loaded.sequences, [None] * len(loaded.sequences), [[] for _ in loaded.sequences], loaded.skipped
    seq = load_capture(path, "kinect" if fmt == "msrc12" else fmt, opts)
    return [seq], [None], [[]], []


def cmd_query(data: str, query: str, top: int, method: str, refine: bool = True, expand: int = 0) -> dict:
    opts = LoadOptions()
    seqs, labels, tags, skipped = _load_data(data, opts)
    if not seqs:
        raise RmdbError(f"--data {data}: no readable capture")
    if method in ("matchweb-p", "bof-p"):
        skeletons = {s.skeleton for s in seqs}
        fmt, qpath, a_s, b_s = parse_query(query)
        qseq = load_capture(qpath, fmt, opts)
        if {qseq.skeleton} != skeletons:
            raise RmdbError(f"method {method} compares marker positions and needs one skeleton; "
                            f"data has {sorted(skeletons)}, query {qseq.skeleton} (use bomf or matchweb-f)")
    if expand < 0:
        raise RmdbError(f"--expand: {expand} is out of range")
    idx = MotionIndex(method, replace(RetrievalConfig(), refine=refine, expand=expand))
    t0 = time.perf_counter()
    idx.build(seqs, _progress(f"build {method}"))
    build_s = time.perf_counter() - t0
    fmt, qpath, a_s, b_s = parse_query(query)
    qseq = load_capture(qpath, fmt, opts)
    a = 0 if a_s is None else int(round(a_s * qseq.rate_hz))
    b = qseq.n_frames if b_s is None else min(qseq.n_frames, int(round(b_s * qseq.rate_hz)))
    if b - a < 2:
        raise RmdbError(f"--query {query}: the span holds fewer than two frames")
    t1 = time.perf_counter()
    qfeat = idx.query_features(qseq, a, b)
    spans = idx.query(qfeat, top=top)
    query_ms = 1e3 * (time.perf_counter() - t1)
    rate = seqs[0].rate_hz
    rows = []
    for s in spans:
        row = {"file": seqs[s.recording].source, "start_s": s.start / rate, "end_s": s.stop / rate,
               "score": s.score}
        if labels[s.recording] is not None:
            row["gesture"] = labels[s.recording]
            row["contains_action_point"] = any(s.start <= t < s.stop for t in tags[s.recording])
        rows.append(row)
    return {"method": method, "query": {"file": str(qpath), "skeleton": qseq.skeleton,
                                        "start_s": a / qseq.rate_hz, "end_s": b / qseq.rate_hz},
            "data": data, "recordings": len(seqs), "frames": idx.n_frames_, "build_s": build_s,
            "query_ms": query_ms, "spans": rows, "skipped": [{"file": f, "reason": r} for f, r in skipped]}


def cmd_codebook(data: str, out: str, method: str = "bomf") -> dict:
    if method not in ("bomf", "bof-p"):
        raise RmdbError("--method: codebooks exist for bomf and bof-p")
    seqs, *_ = _load_data(data, LoadOptions())
    idx = MotionIndex(method, replace(RetrievalConfig(), refine=False)).build(seqs, _progress("fit"))
    idx.bag_.save(out)
    return {"out": out, "method": method, "frames": idx.n_frames_,
            "factors": [{"name": f.name, "k": f.k} for f in idx.bag_.factors]}


def plot_scalogram(capture: str, out_png: str) -> dict:
    """Fig. 3.3: m_torso, m_left, m_right of a capture over time and frequency."""
    from ...atomic import atomic_open
    from ...extras import pyplot

    fmt, path, a_s, b_s = parse_query(capture)
    seq = load_capture(path, fmt, LoadOptions())
    cfg = FeatureConfig()
    spec = movement_spectra(seq, cfg)
    a = 0 if a_s is None else int(a_s * seq.rate_hz)
    b = seq.n_frames if b_s is None else int(b_s * seq.rate_hz)
    spec = spec[a:b]
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    f = cfg.frequencies_hz
    t = (a + np.arange(len(spec))) / seq.rate_hz
    for k, (ax, title) in enumerate(zip(axes, ("(a) m_torso", "(b) m_left", "(c) m_right"))):
        ax.pcolormesh(t, f, np.log1p(spec[:, k].T / cfg.spectrum_ref), shading="auto", cmap="magma")
        ax.set_yscale("log")
        ax.set_ylabel("frequency [Hz]")
        ax.set_title(title, fontsize=9, loc="left")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(Path(seq.source).name, fontsize=9)
    fig.tight_layout()
    with atomic_open(out_png, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
    return {"out": out_png, "frames": int(len(spec)), "scales": int(cfg.n_scales)}


def plot_histogram(capture: str, codebook: str | None, data: str | None, out_png: str) -> dict:
    """Fig. 4.3: the Bag-of-motion-features histogram (level 0) of a capture span, per factor."""
    from ...atomic import atomic_open
    from ...extras import pyplot
    from .bag_of_features import BagOfFeatures, cumulative_weights, pyramid_histograms
    from .features import motion_features

    fmt, path, a_s, b_s = parse_query(capture)
    seq = load_capture(path, fmt, LoadOptions())
    feat, _ = motion_features(seq)
    if codebook:
        bag = BagOfFeatures.load(codebook)
    else:
        seqs = _load_data(data, LoadOptions())[0] if data else [seq]
        idx = MotionIndex("bomf", replace(RetrievalConfig(), refine=False)).build(seqs)
        bag = idx.bag_
    a = 0 if a_s is None else int(a_s * seq.rate_hz)
    b = seq.n_frames if b_s is None else int(b_s * seq.rate_hz)
    h = pyramid_histograms(cumulative_weights(bag.weights(feat[a:b])), np.array([0]), np.array([b - a]), 0)[0]
    plt = pyplot()
    fig, axes = plt.subplots(1, len(bag.factors), figsize=(2.0 * len(bag.factors) + 2, 2.8), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, fac, off in zip(axes, bag.factors, bag.offsets):
        ax.bar(np.arange(fac.k), h[off:off + fac.k], color="tab:blue")
        ax.set_title(fac.name, fontsize=9)
        ax.set_xticks(np.arange(fac.k))
    axes[0].set_ylabel("frequency (per frame)")
    fig.suptitle(f"{Path(seq.source).name} [{a / seq.rate_hz:.1f}-{b / seq.rate_hz:.1f} s]", fontsize=9)
    fig.tight_layout()
    with atomic_open(out_png, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
    return {"out": out_png, "histogram": [float(x) for x in h], "factors": [f.name for f in bag.factors]}


__all__ = ["cmd_evaluate", "cmd_query", "cmd_codebook", "plot_scalogram", "plot_histogram",
           "parse_persons", "parse_methods", "parse_query"]
