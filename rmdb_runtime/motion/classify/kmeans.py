"""Deterministic k-means (k-means++ seeding, Lloyd iterations) on plain numpy arrays."""

from __future__ import annotations

import numba
import numpy as np


def kmeans(x: np.ndarray, k: int, seed: int = 0, iters: int = 30, max_fit_rows: int = 30_000,
           tol: float = 1e-4) -> np.ndarray:
    """Centres (k, D) of the rows of x (NaN rows ignored); fitted on at most `max_fit_rows`
    rows drawn with the seed (500 rows per centre even at K = 60: the codebook does not
    change measurably and the build stays fast). Stops when no centre moves more than `tol`
    of the data's spread."""
    rng = np.random.default_rng(seed)
    x = x[np.isfinite(x).all(axis=1)]
    if len(x) < k:
        raise ValueError(f"k-means needs at least {k} valid rows, got {len(x)}")
    if len(x) > max_fit_rows:
        x = x[rng.choice(len(x), max_fit_rows, replace=False)]
    x = x.astype(np.float64)
    spread = float(x.std(axis=0).max()) or 1.0
    centres = np.empty((k, x.shape[1]))
    centres[0] = x[rng.integers(len(x))]
    d2 = ((x - centres[0]) ** 2).sum(axis=1)
    for c in range(1, k):
        total = d2.sum()
        pick = rng.integers(len(x)) if total <= 0 else rng.choice(len(x), p=d2 / total)
        centres[c] = x[pick]
        d2 = np.minimum(d2, ((x - centres[c]) ** 2).sum(axis=1))
    labels = None
    for _ in range(iters):
        # nearest centre: |x|^2 is the same for every centre, so argmin of |c|^2 - 2 x.c
        new = np.argmin((centres ** 2).sum(axis=1)[None, :] - 2.0 * (x @ centres.T), axis=1)
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        counts = np.bincount(labels, minlength=k)
        sums = _centre_sums(x, labels, k)
        filled = counts > 0
        moved = np.zeros(k)
        moved[filled] = np.abs(sums[filled] / counts[filled, None] - centres[filled]).max(axis=1)
        centres[filled] = sums[filled] / counts[filled, None]
        if moved.max() <= tol * spread:
            break
    return centres


def assign(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Nearest centre of each row; -1 for rows with NaN."""
    ok = np.isfinite(x).all(axis=1)
    out = np.full(len(x), -1, dtype=np.int32)
    xv = x[ok]
    d = (xv ** 2).sum(1)[:, None] - 2.0 * xv @ centres.T + (centres ** 2).sum(1)[None, :]
    out[ok] = np.argmin(d, axis=1)
    return out


@numba.njit(cache=True, nogil=True)
def _centre_sums(x, labels, k):
    """Per-centre sums of the rows, each added in row order (what np.bincount with weights
    does column by column, in one pass over the rows instead of one per column)."""
    sums = np.zeros((k, x.shape[1]))
    for i in range(x.shape[0]):
        c = labels[i]
        for d in range(x.shape[1]):
            sums[c, d] += x[i, d]
    return sums
