"""Kinect v1 skeleton CSV (MSRC-12 layout) and its tagstream of gesture action points.

A row is a timestamp in microseconds and then 20 joints x (x, y, z, w) in metres, in the Kinect
SDK's camera frame. A row of zeros is an untracked frame: it becomes NaN, never a pose at the
sensor's origin.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import MocapError
from .text_values import first_non_number

VALUES_PER_JOINT = 4
TAG_TICK_DIVISOR = 49875   # MSRC-12 README: us = (tick * 1000 + 49875 / 2) / 49875


@dataclass
class KinectCsv:
    times_s: np.ndarray      # (T,) seconds from the file's own clock
    joints_m: np.ndarray     # (T, J, 3), NaN for untracked frames
    path: str


def read_kinect_csv(path: str | Path, n_joints: int) -> KinectCsv:
    path = Path(path)
    n_cols = 1 + VALUES_PER_JOINT * n_joints
    a = _parse_fast(path, n_cols)
    if a is None:
        a = _parse_checked(path, n_joints, n_cols)
    times_us = a[:, 0]
    if np.any(np.diff(times_us) <= 0):
        k = int(np.flatnonzero(np.diff(times_us) <= 0)[0])
        raise MocapError(path, "timestamps must increase", k + 2)
    xyzw = a[:, 1:].reshape(len(a), n_joints, VALUES_PER_JOINT)
    joints = xyzw[:, :, :3].copy()
    untracked = ~np.any(a[:, 1:] != 0.0, axis=1)
    joints[untracked] = np.nan
    if untracked.all():
        raise MocapError(path, "no tracked frame (every row is zeros)")
    return KinectCsv(times_us * 1e-6, joints, str(path))


def _parse_fast(path: Path, n_cols: int) -> np.ndarray | None:
    """numpy's C parser over the whole file (2-3x faster than a row at a time); None when the
    file is anything but well formed, so the checked parser names the line and the fault."""
    try:
        text = path.read_text(encoding="ascii", errors="replace").replace(",", " ")
        a = np.loadtxt(text.splitlines(), dtype=np.float64, comments=None, ndmin=2)
    except (ValueError, OSError):
        return None
    if a.size == 0 or a.shape[1] != n_cols or not np.isfinite(a).all():
        return None
    return a


def _parse_checked(path: Path, n_joints: int, n_cols: int) -> np.ndarray:
    rows = []
    with open(path, "r", encoding="ascii", errors="replace") as fh:
        for line_no, line in enumerate(fh, start=1):
            parts = line.replace(",", " ").split()
            if not parts:
                continue
            if len(parts) != n_cols:
                raise MocapError(path, f"{len(parts)} columns, a {n_joints}-joint Kinect row has {n_cols}",
                                 line_no)
            try:
                row = [float(p) for p in parts]
            except ValueError:
                bad = first_non_number(parts)
                raise MocapError(path, f"{bad!r} is not a number", line_no) from None
            if not np.isfinite(row).all():
                raise MocapError(path, "NaN or infinite value", line_no)
            rows.append(row)
    if not rows:
        raise MocapError(path, "empty file")
    return np.asarray(rows)


def read_tagstream(path: str | Path) -> list[tuple[float, str]]:
    """(time_s on the CSV's clock, gesture label) for every tagged action point."""
    path = Path(path)
    tags = []
    with open(path, "r", encoding="utf-8", errors="replace") as fh:
        for line_no, line in enumerate(fh, start=1):
            line = line.strip()
            if not line or line.lower().startswith("xqpctick"):
                continue
            tick, sep, label = line.partition(";")
            if not sep:
                raise MocapError(path, f"expected 'tick;label', got {line[:40]!r}", line_no)
            try:
                us = (int(tick) * 1000 + TAG_TICK_DIVISOR // 2) // TAG_TICK_DIVISOR
            except ValueError:
                raise MocapError(path, f"bad tick {tick!r}", line_no) from None
            tags.append((us * 1e-6, label.strip()))
    return tags

