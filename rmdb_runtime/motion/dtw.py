"""Dynamic time warping (thesis 3.4.3): examples of a gesture are aligned to a reference so
the Welsch blend of eq. 3.10 averages matching phases, not a stroke with a pause."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _dtw_cost(a, b):
    n, m = a.shape[0], b.shape[0]
    d = np.full((n + 1, m + 1), np.inf)
    d[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = 0.0
            for k in range(a.shape[1]):
                diff = a[i - 1, k] - b[j - 1, k]
                c += diff * diff
            c = np.sqrt(c)
            best = d[i - 1, j - 1]
            if d[i - 1, j] < best:
                best = d[i - 1, j]
            if d[i, j - 1] < best:
                best = d[i, j - 1]
            d[i, j] = c + best
    return d


def dtw_path(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Optimal monotone alignment of a (n, D) and b (m, D): (k, 2) index pairs, mean cost."""
    d = _dtw_cost(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64))
    i, j = a.shape[0], b.shape[0]
    path = [(i - 1, j - 1)]
    while i > 1 or j > 1:
        if i == 1:
            j -= 1
        elif j == 1:
            i -= 1
        else:
            k = int(np.argmin((d[i - 1, j - 1], d[i - 1, j], d[i, j - 1])))
            i, j = ((i - 1, j - 1), (i - 1, j), (i, j - 1))[k]
        path.append((i - 1, j - 1))
    path = np.array(path[::-1])
    return path, float(d[a.shape[0], b.shape[0]] / len(path))


def warp_to(reference: np.ndarray, example: np.ndarray) -> np.ndarray:
    """The example re-timed onto the reference's frames: for every reference frame, the mean
    of the example frames DTW matched to it. Same length as the reference."""
    path, _ = dtw_path(reference, example)
    out = np.zeros((reference.shape[0], example.shape[1]))
    count = np.zeros(reference.shape[0])
    np.add.at(out, path[:, 0], example[path[:, 1]])
    np.add.at(count, path[:, 0], 1.0)
    return out / count[:, None]
