"""Bag-of-motion-features (thesis 3.3.3, 4.1.1): per-factor k-means codebooks, temporal-pyramid
histograms over sliding windows, and the weighted histogram intersection of eq. 3.8-3.9.

The estimator follows scikit-learn's shape: parameters in __init__, `fit` learns the codebooks
(attributes ending in `_`), `transform` turns per-frame features into codewords; `save`/`load`
use plain npz arrays (no pickle).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from ...atomic import atomic_open
from .kmeans import assign, kmeans


@dataclass(frozen=True)
class Factor:
    name: str
    start: int      # column range of the factor in the feature vector
    stop: int
    k: int          # codebook size


class BagOfFeatures:
    """Codebooks per factor (K_m = 4 for each m subset, K_a = 6 for each a subset: K = 30 for
    the Bag-of-motion-features; one factor with K = 60 for method (d) on positions p)."""

    def __init__(self, factors: list[Factor], levels: int = 2, seed: int = 0, soft: float = 0.0):
        self.factors = list(factors)
        self.levels = int(levels)
        self.seed = int(seed)
        self.soft = float(soft)      # 0: hard assignment (the thesis); > 0: kernel codebook width

    @property
    def n_bins(self) -> int:
        return sum(f.k for f in self.factors)

    @property
    def offsets(self) -> np.ndarray:
        return np.cumsum([0] + [f.k for f in self.factors])[:-1]

    def fit(self, features: list[np.ndarray] | np.ndarray, threads: int = 1) -> "BagOfFeatures":
        """One codebook per factor, `threads` factors at a time (each is its own seeded
        k-means on its own columns: the same codebooks in any order)."""
        x = np.concatenate(features) if isinstance(features, list) else features

        def one(n: int) -> tuple[np.ndarray, float]:
            f = self.factors[n]
            cb = kmeans(x[:, f.start:f.stop], f.k, seed=self.seed + n)
            # kernel width: the median distance of a frame to its nearest centre
            return cb, _median_nearest(x[:, f.start:f.stop], cb)

        fitted = in_threads(one, range(len(self.factors)), threads)
        self.codebooks_ = [cb for cb, _ in fitted]
        self.sigma_ = np.array([sig for _, sig in fitted])
        return self

    def weights(self, features: np.ndarray) -> np.ndarray:
        """(T, D) -> (T, n_bins) bin weights; each factor's weights of a valid frame sum to 1.
        Hard assignment puts the whole count in the nearest bin (the thesis); with `soft` > 0
        the count spreads over near centres, exp(-(d^2 - d_min^2) / (2 (soft sigma)^2))."""
        out = np.zeros((len(features), self.n_bins), dtype=np.float64)
        for f, cb, off, sig in zip(self.factors, self.codebooks_, self.offsets, self.sigma_):
            x = features[:, f.start:f.stop]
            ok = np.isfinite(x).all(axis=1)
            xv = x[ok]
            d2 = np.maximum((xv ** 2).sum(1)[:, None] - 2.0 * xv @ cb.T + (cb ** 2).sum(1)[None, :], 0.0)
            if self.soft > 0:
                w = np.exp(-(d2 - d2.min(axis=1, keepdims=True)) / (2.0 * (self.soft * sig) ** 2 + 1e-12))
                w /= w.sum(axis=1, keepdims=True)
            else:
                w = np.zeros_like(d2)
                w[np.arange(len(d2)), np.argmin(d2, axis=1)] = 1.0
            out[np.flatnonzero(ok)[:, None], off + np.arange(f.k)[None, :]] = w
        return out

    def transform(self, features: np.ndarray) -> np.ndarray:
        """(T, D) features -> (T, n_factors) global bin indices; -1 where a frame is invalid."""
        out = np.empty((len(features), len(self.factors)), dtype=np.int32)
        for n, (f, cb, off) in enumerate(zip(self.factors, self.codebooks_, self.offsets)):
            lab = assign(features[:, f.start:f.stop], cb)
            out[:, n] = np.where(lab >= 0, lab + off, -1)
        return out

    def save(self, path: str | Path) -> None:
        arrays = {f"codebook_{n}": cb for n, cb in enumerate(self.codebooks_)}
        arrays["factor_names"] = np.array([f.name for f in self.factors])
        arrays["factor_ranges"] = np.array([[f.start, f.stop, f.k] for f in self.factors], dtype=np.int64)
        arrays["levels"] = np.array(self.levels)
        arrays["seed"] = np.array(self.seed)
        arrays["soft"] = np.array(self.soft)
        arrays["sigma"] = self.sigma_
        with atomic_open(path, "wb") as fh:
            np.savez(fh, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "BagOfFeatures":
        with np.load(path, allow_pickle=False) as z:
            factors = [Factor(str(n), int(a), int(b), int(k))
                       for n, (a, b, k) in zip(z["factor_names"], z["factor_ranges"])]
            obj = cls(factors, levels=int(z["levels"]), seed=int(z["seed"]), soft=float(z["soft"]))
            obj.codebooks_ = [z[f"codebook_{n}"] for n in range(len(factors))]
            obj.sigma_ = z["sigma"]
        return obj


def in_threads(fn, items, threads: int) -> list:
    """[fn(x) for x in items], `threads` at a time (numpy and the nogil kernels release the GIL)."""
    items = list(items)
    if threads <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(fn, items))


def pyramid_weights(levels: int) -> np.ndarray:
    """Eq. 3.9: 1/2^L for level 0, 1/2^(L-l+1) for level l >= 1."""
    return np.array([1.0 / 2 ** levels] + [1.0 / 2 ** (levels - l + 1) for l in range(1, levels + 1)])


def _median_nearest(x: np.ndarray, centres: np.ndarray) -> float:
    x = x[np.isfinite(x).all(axis=1)]
    if len(x) > 20_000:
        x = x[:: len(x) // 20_000]
    d2 = (x ** 2).sum(1)[:, None] - 2.0 * x @ centres.T + (centres ** 2).sum(1)[None, :]
    return float(np.sqrt(np.maximum(np.median(d2.min(axis=1)), 1e-12)))


def cumulative_weights(weights: np.ndarray) -> np.ndarray:
    """(T+1, n_bins) running sums of per-frame bin weights (soft or hard)."""
    out = np.zeros((len(weights) + 1, weights.shape[1]), dtype=np.float64)
    np.cumsum(weights, axis=0, out=out[1:])
    return out


def cumulative_counts(codes: np.ndarray, n_bins: int) -> np.ndarray:
    """(T+1, n_bins) running counts, so any window's histogram is one subtraction."""
    onehot = np.zeros((len(codes), n_bins), dtype=np.int32)
    rows = np.repeat(np.arange(len(codes)), codes.shape[1])
    flat = codes.ravel()
    ok = flat >= 0
    np.add.at(onehot, (rows[ok], flat[ok]), 1)
    out = np.zeros((len(codes) + 1, n_bins), dtype=np.int32)
    np.cumsum(onehot, axis=0, out=out[1:])
    return out


@numba.njit(cache=True, nogil=True)
def _pyramid_rows(cum, starts, stops, levels, n_bins):
    n_cells = 2 ** (levels + 1) - 1
    out = np.zeros((len(starts), n_cells * n_bins), dtype=np.float32)
    for w in range(len(starts)):
        a, b = starts[w], stops[w]
        width = b - a
        col = 0
        for lev in range(levels + 1):
            cells = 2 ** lev
            for c in range(cells):
                ca = a + (width * c) // cells
                cb = a + (width * (c + 1)) // cells
                for i in range(n_bins):
                    out[w, col + i] = (cum[cb, i] - cum[ca, i]) / width   # H / w of eq. 3.8
                col += n_bins
    return out


def pyramid_histograms(cum: np.ndarray, starts: np.ndarray, stops: np.ndarray, levels: int) -> np.ndarray:
    """Normalised temporal-pyramid histograms H^l / w (Fig. 3.4) of windows [start, stop)."""
    return _pyramid_rows(cum, np.asarray(starts, np.int64), np.asarray(stops, np.int64), levels, cum.shape[1])


@numba.njit(cache=True, nogil=True, parallel=True)
def _intersections(query, rows, level_cols, weights):
    n = rows.shape[0]
    out = np.empty(n, dtype=np.float64)
    n_lev = len(weights)
    denom = np.zeros(n_lev)
    for lev in range(n_lev):
        for i in range(level_cols[lev], level_cols[lev + 1]):
            denom[lev] += query[i]
    for w in numba.prange(n):
        total = 0.0
        for lev in range(n_lev):
            s = 0.0
            for i in range(level_cols[lev], level_cols[lev + 1]):
                q = query[i]
                r = rows[w, i]
                s += q if q < r else r
            if denom[lev] > 0:
                total += weights[lev] * s / denom[lev]
        out[w] = total
    return out


def intersection_scores(query: np.ndarray, rows: np.ndarray, levels: int, n_bins: int) -> np.ndarray:
    """I(A, B) of eq. 3.9 between one query pyramid (A) and many window pyramids (B)."""
    return _intersections(query.astype(np.float32), rows, _level_cols(levels, n_bins), pyramid_weights(levels))


@numba.njit(cache=True, nogil=True, parallel=True)
def _intersections_u8(query, rows, level_cols, weights):
    n = rows.shape[0]
    out = np.empty(n, dtype=np.float64)
    n_lev = len(weights)
    scale = np.zeros(n_lev)
    for lev in range(n_lev):
        denom = 0
        for i in range(level_cols[lev], level_cols[lev + 1]):
            denom += query[i]
        scale[lev] = weights[lev] / denom if denom > 0 else 0.0
    for w in numba.prange(n):
        row = rows[w]
        total = 0.0
        for lev in range(n_lev):
            # a level's columns as views, indexed from 0: the compiler can then prove every
            # index non-negative, drops the wrap-around check and vectorises the byte minima
            # (3-4x faster than indexing from level_cols[lev]; the same integer sums)
            a, b = level_cols[lev], level_cols[lev + 1]
            q_lev, r_lev = query[a:b], row[a:b]
            s = 0
            for i in range(b - a):
                x, y = q_lev[i], r_lev[i]
                s += x if x < y else y
            total += scale[lev] * s
        out[w] = total
    return out


def _level_cols(levels: int, n_bins: int) -> np.ndarray:
    return np.array([0] + [n_bins * (2 ** (l + 1) - 1) for l in range(levels + 1)], dtype=np.int64)


def intersection_scores_quantised(query: np.ndarray, rows: np.ndarray, levels: int, n_bins: int) -> np.ndarray:
    """Eq. 3.9 on histograms stored as integer shares (uint8 255ths, query and windows alike):
    one vector minimum of bytes per window (the float version's scan, at a quarter of the memory)."""
    return _intersections_u8(np.ascontiguousarray(query, np.uint8), rows, _level_cols(levels, n_bins),
                             pyramid_weights(levels))
