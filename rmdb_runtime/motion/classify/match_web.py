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
    """-> (cost (m,), start (m,)): the best mean frame distance of matching the whole query
    to data[start..j], for every end j. Steps (1, 1), (1, 2) and (2, 1) only (Itakura-style
    slope limits): the matched span is between half and twice the query's length and a query
    can never fold onto a few data frames, which unconstrained subsequence DTW lets it do.
    Invalid data frames cannot be on a path."""
    n, d = query.shape
    m = data.shape[0]
    inf = np.inf
    # rows i (c0), i-1 (c1), i-2 (c2) as three buffers that rotate: no modulo indexing, and
    # the step choice reads its three candidates once (twice as fast, the same comparisons
    # in the same order, so the same result bit for bit)
    c0, c1, c2 = np.full(m, inf), np.full(m, inf), np.full(m, inf)
    l0, l1, l2 = np.zeros(m, np.int64), np.zeros(m, np.int64), np.zeros(m, np.int64)
    s0, s1, s2 = np.zeros(m, np.int64), np.zeros(m, np.int64), np.zeros(m, np.int64)
    # frame distances of query row i to every data frame, feature by feature: the loop over j
    # is contiguous and vectorises (half the time), and each distance still sums its features
    # in the same order, so the result is bit-for-bit the frame-by-frame one
    data_t = np.ascontiguousarray(data.T)
    sq = np.empty(m)
    for i in range(n):
        sq[:] = 0.0
        for k in range(d):
            qk = query[i, k]
            for j in range(m):
                diff = qk - data_t[k, j]
                sq[j] += diff * diff
        if i == 0:
            for j in range(m):                                              # free start
                if data_valid[j]:
                    c0[j], l0[j], s0[j] = np.sqrt(sq[j]), 1, j
                else:
                    c0[j], l0[j], s0[j] = inf, 0, 0
        else:
            for j in range(m):
                best, blen, bst = inf, 0, 0
                if j >= 1 and c1[j - 1] < best:                             # (1, 1)
                    best, blen, bst = c1[j - 1], l1[j - 1], s1[j - 1]
                if j >= 2 and c1[j - 2] < best:                             # (1, 2): data runs faster
                    best, blen, bst = c1[j - 2], l1[j - 2], s1[j - 2]
                if i >= 2 and j >= 1 and c2[j - 1] < best:                  # (2, 1): data runs slower
                    best, blen, bst = c2[j - 1], l2[j - 1], s2[j - 1]
                # invalid data frames cannot be on a path
                c0[j] = best + np.sqrt(sq[j]) if data_valid[j] else inf
                l0[j], s0[j] = blen + 1, bst
        c0, c1, c2 = c2, c0, c1
        l0, l1, l2 = l2, l0, l1
        s0, s1, s2 = s2, s0, s1
    out = np.empty(m)                       # after the last rotation, row n-1 is c1
    for j in range(m):
        out[j] = c1[j] / l1[j] if c1[j] < inf else inf
    return out, s1.copy()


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
    return fused_match_regions([query], data, valid, min_len)


def fused_match_regions(queries: list[np.ndarray], data: np.ndarray, valid: np.ndarray, min_len: int) -> np.ndarray:
    """`match_regions` for several clips of one motion (beyond the thesis): at every end frame
    the clips' costs are averaged, and the regions are the local minima of that mean, each
    starting where the first clip's match starts."""
    curves = [subsequence_dtw(q, data, valid) for q in queries]
    cost = curves[0][0] if len(curves) == 1 else np.mean([c for c, _ in curves], axis=0)
    start = curves[0][1]
    ends = local_minima(cost, max(1, len(queries[0]) // 2))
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
def refine_spans(query, data, valid, rec_offset, rec_len, spans, margin, min_len, min_inside):
    """refine_span for many (recording, start, stop) rows at once, spread over the cores;
    `data`/`valid` hold every recording back to back from `rec_offset`. A refined region must
    lie at least `min_inside` within its window, so the DP adjusts the boundaries of what the
    histograms found instead of wandering into the margin. -> (k, 3): start, stop, cost."""
    out = np.empty((spans.shape[0], 3), dtype=np.float64)
    for k in numba.prange(spans.shape[0]):
        r, start, stop = spans[k, 0], spans[k, 1], spans[k, 2]
        a = max(0, start - margin)
        b = min(rec_len[r], stop + margin)
        o = rec_offset[r]
        cost, st = subsequence_dtw(query, data[o + a:o + b], valid[o + a:o + b])
        best, bj = np.inf, -1
        for j in range(b - a):
            length = j + 1 - st[j]
            inside = min(a + j + 1, stop) - max(a + st[j], start)
            if length >= min_len and inside >= min_inside * length and cost[j] < best:
                best, bj = cost[j], j
        if bj < 0:
            out[k, 0], out[k, 1], out[k, 2] = start, stop, np.inf
        else:
            out[k, 0], out[k, 1], out[k, 2] = a + st[bj], a + bj + 1, best
    return out
