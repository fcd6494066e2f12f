"""C3D reader (the pure-Python `c3d` package): labelled 3-D points, in the file's units.

Points with a negative residual are invalid in C3D and become NaN.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import MocapError


def read_c3d(path: str | Path) -> tuple[list[str], np.ndarray, float, str]:
    """(labels, (T, N, 3) positions, rate_hz, units string such as 'mm')."""
    import c3d  # imported here: only C3D users need it

    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        raise MocapError(path, "empty or missing file")
    try:
        with open(path, "rb") as fh:
            reader = c3d.Reader(fh)
            labels = [s.strip() for s in reader.point_labels]
            rate_hz = float(reader.point_rate)
            try:
                units = reader.get("POINT:UNITS").string_value.strip() or "mm"
            except (AttributeError, KeyError, TypeError):
                units = "mm"
            frames = []
            for _, points, _analog in reader.read_frames():
                xyz = np.array(points[:, :3], dtype=np.float64)
                xyz[points[:, 3] < 0] = np.nan
                frames.append(xyz)
    except MocapError:
        raise
    except Exception as exc:  # the c3d package raises bare ValueError/struct.error on bad files
        raise MocapError(path, f"not a readable C3D file: {exc}") from None
    if not frames:
        raise MocapError(path, "no frames")
    return labels, np.stack(frames), rate_hz, units
