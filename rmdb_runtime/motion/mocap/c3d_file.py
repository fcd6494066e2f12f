"""C3D reader (the pure-Python `c3d` package): labelled 3-D points, in the file's units.

Points with a negative residual are invalid in C3D and become NaN. A file holding fewer
frames than its header declares (a truncated copy or an interrupted export) is refused: the
`c3d` package stops quietly at the end of the data, and a capture cut short would enter the
database as a shorter gesture.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ...errors import MocapError


def read_c3d(path: str | Path) -> tuple[list[str], np.ndarray, float, str]:
    """(labels, (T, N, 3) positions, rate_hz, units string such as 'mm')."""
    from ...extras import require

    c3d = require("c3d", "reading C3D captures")  # imported here: only C3D users need it

    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        raise MocapError(path, "empty or missing file")
    try:
        with open(path, "rb") as fh:
            reader = c3d.Reader(fh)
            labels = [s.strip() for s in reader.point_labels]
            rate_hz = float(reader.point_rate)
            declared = int(reader.frame_count)
            try:
                units = reader.get("POINT:UNITS").string_value.strip() or "mm"
            except (AttributeError, KeyError, TypeError):
                units = "mm"
            frames = []
            with warnings.catch_warnings():      # its end-of-file warning: our error says it
                warnings.simplefilter("ignore", UserWarning)
                read = list(reader.read_frames())
            for _, points, _analog in read:
                xyz = np.array(points[:, :3], dtype=np.float64)
                xyz[points[:, 3] < 0] = np.nan
                frames.append(xyz)
    except MocapError:
        raise
    except Exception as exc:  # the c3d package raises bare ValueError/struct.error on bad files
        raise MocapError(path, f"not a readable C3D file: {exc}") from None
    if not frames:
        raise MocapError(path, f"no frames (the header declares {declared})")
    if len(frames) < declared:
        raise MocapError(path, f"truncated: {len(frames)} of the {declared} frames its header declares")
    return labels, np.stack(frames), rate_hz, units
