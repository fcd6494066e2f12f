"""Captures as the commands name them: `FORMAT:DIR`, `FORMAT:FILE` and a span of one file,
`FORMAT:FILE@start_s-end_s`; loaded with their labels where the format has them (MSRC-12)."""

from __future__ import annotations

import re
from pathlib import Path

from ...errors import RmdbError
from ...progress import Progress
from ..mocap.load import LoadOptions, load_capture, load_directory, parse_source
from .evaluation import load_msrc12

_SPAN = re.compile(r"@([0-9.]+)-([0-9.]+)$")


def parse_capture_span(text: str) -> tuple[str, Path, float | None, float | None]:
    """'bvh:FILE@1.5-3.0' -> ('bvh', FILE, 1.5, 3.0); the time range is optional."""
    span = None
    m = _SPAN.search(text)
    if m:
        span = (float(m.group(1)), float(m.group(2)))
        text = text[:m.start()]
        if span[1] <= span[0]:
            raise RmdbError(f"--query: the span end {span[1]} s must be after its start {span[0]} s")
    fmt, path = parse_source(text)
    if fmt == "msrc12":
        fmt = "kinect"
    return fmt, path, (span[0] if span else None), (span[1] if span else None)


def load_captures(data: str, opts: LoadOptions):
    """(sequences, gesture labels or None, action-point frames, skipped files) of `data`."""
    fmt, path = parse_source(data)
    if path.is_dir():
        if fmt == "msrc12":
            recs, skipped = load_msrc12(path, opts=opts, progress=Progress("load"))
            return [r.seq for r in recs], [r.gesture for r in recs], [list(r.tags) for r in recs], skipped
        loaded = load_directory(path, fmt, opts, progress=Progress("load"))
        return loaded.sequences, [None] * len(loaded.sequences), [[] for _ in loaded.sequences], loaded.skipped
    seq = load_capture(path, "kinect" if fmt == "msrc12" else fmt, opts)
    return [seq], [None], [[]], []
