"""Match Web's DP matching (thesis 3.4.1) as subsequence DTW, and its use for coarse-to-fine
refinement (3.4.2).

For a query A (n frames) against a long sequence B, D[i, j] is the least cumulative
frame-distance of a monotone path matching A[0..i] to a stretch of B ending at j that may
start anywhere (free start row). Local minima over j of the length-normalised D[n-1, j] are
the similar regions of Fig. 3.5; each carries its start, so a region is (start, end, cost).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def subsequence_dtw(query, data, data_valid):
    """-> (cost (m,), start (m,)): the best length-normalised cost of matching the whole query
    to data[start..j], for every end j. Invalid data frames cannot be on a path."""
    n, d = query.shape
    m = data.shape[0]
    inf = np.inf
    prev_cost = np.empty(m)
    prev_len = np.empty(m, dtype=np.int64)
    prev_start = np.empty(m, dtype=np.int64)
    cur_cost = np.empty(m)
    cur_len = np.empty(m, dtype=np.int64)
    cur_start = np.empty(m, dtype=np.int64)
    for i in range(n):
        for j in range(m):
            if not data_valid[j]:
                cur_cost[j] = inf
                cur_len[j] = 1
                cur_start[j] = j
                continue
            c = 0.0
            for k in range(d):
                diff = query[i, k] - data[j, k]
                c += diff * diff
            c = np.sqrt(c)
            if i == 0:
                best, blen, bstart = 0.0, 0, j            # free start anywhere in B
            else:
                best, blen, bstart = prev_cost[j], prev_len[j], prev_start[j]       # (i-1, j)
                if j > 0:
                    if prev_cost[j - 1] <= best:                                      # (i-1, j-1)
                        best, blen, bstart = prev_cost[j - 1], prev_len[j - 1], prev_start[j - 1]
                    if cur_cost[j - 1] < best:                                        # (i, j-1)
                        best, blen, bstart = cur_cost[j - 1], cur_len[j - 1], cur_start[j - 1]
            cur_cost[j] = best + c
            cur_len[j] = blen + 1
            cur_start[j] = bstart
        for j in range(m):
            prev_cost[j] = cur_cost[j]
            prev_len[j] = cur_len[j]
            prev_start[j] = cur_start[j]
    out = np.empty(m)
    for j in range(m):
        out[j] = prev_cost[j] / prev_len[j] if prev_cost[j] < inf else inf
    return out, prev_start.copy()


def local_minima(cost: np.ndarray, radius: int) -> np.ndarray:
    """Indices j where cost[j] is the minimum of cost[j-radius .. j+radius] (and finite)."""
    from scipy.ndimage import minimum_filter1d

    finite = np.isfinite(cost)
    c = np.where(finite, cost, np.inf)
    mins = minimum_filter1d(c, size=2 * radius + 1, mode="nearest")
    return np.flatnonzero(finite & (c <= mins))


def match_regions(query: np.ndarray, data: np.ndarray, valid: np.ndarray, min_len: int) -> np.ndarray:
    """Similar regions of `query` in `data`: (k, 3) rows of (start, stop, cost), best first.
    Regions shorter than `min_len` frames (a query collapsed onto a pose) are dropped."""
    cost, start = subsequence_dtw(query, data, valid)
    ends = local_minima(cost, max(1, len(query) // 2))
    rows = np.array([(start[j], j + 1, cost[j]) for j in ends if j + 1 - start[j] >= min_len],
                    dtype=np.float64).reshape(-1, 3)
    return rows[np.argsort(rows[:, 2], kind="stable")]


def refine_span(query: np.ndarray, data: np.ndarray, valid: np.ndarray, start: int, stop: int,
                margin: int, min_len: int) -> tuple[int, int, float]:
    """Coarse-to-fine (3.4.2): DP-match the query inside [start - margin, stop + margin) of the
    data and return the best region's (start, stop, cost); the window itself when none fits."""
    a = max(0, start - margin)
    b = min(len(data), stop + margin)
    cost, st = subsequence_dtw(query, data[a:b], valid[a:b])
    lengths = np.arange(1, b - a + 1) - st
    cost = np.where(lengths >= min_len, cost, np.inf)
    if not np.isfinite(cost).any():
        return start, stop, np.inf
    j = int(np.argmin(cost))
    return a + int(st[j]), a + j + 1, float(cost[j])


@numba.njit(cache=True, nogil=True, parallel=True)
def refine_spans(query, data, valid, rec_offset, rec_len, spans, margin, min_len):
    """refine_span for many (recording, start, stop) rows at once, spread over the cores;
    `data`/`valid` hold every recording back to back from `rec_offset`."""
    out = np.empty((spans.shape[0], 2), dtype=np.int64)
    for k in numba.prange(spans.shape[0]):
        r, start, stop = spans[k, 0], spans[k, 1], spans[k, 2]
        a = max(0, start - margin)
        b = min(rec_len[r], stop + margin)
        o = rec_offset[r]
        cost, st = subsequence_dtw(query, data[o + a:o + b], valid[o + a:o + b])
        best, bj = np.inf, -1
        for j in range(b - a):
            if j + 1 - st[j] >= min_len and cost[j] < best:
                best, bj = cost[j], j
        if bj < 0:
            out[k, 0], out[k, 1] = start, stop
        else:
            out[k, 0], out[k, 1] = a + st[bj], a + bj + 1
    return out
