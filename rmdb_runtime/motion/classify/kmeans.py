"""Deterministic k-means (k-means++ seeding, Lloyd iterations) on plain numpy arrays."""

from __future__ import annotations

import numpy as np


def kmeans(x: np.ndarray, k: int, seed: int = 0, iters: int = 50, max_fit_rows: int = 60_000) -> np.ndarray:
    """Centres (k, D) of the rows of x (NaN rows ignored); fitted on at most `max_fit_rows`
    rows drawn with the seed, which loses nothing measurable for K <= 60 and keeps a build fast."""
    rng = np.random.default_rng(seed)
    x = x[np.isfinite(x).all(axis=1)]
    if len(x) < k:
        raise ValueError(f"k-means needs at least {k} valid rows, got {len(x)}")
    if len(x) > max_fit_rows:
        x = x[rng.choice(len(x), max_fit_rows, replace=False)]
    x = x.astype(np.float64)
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
        new = assign(x, centres)
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        for c in range(k):
            members = x[labels == c]
            if len(members):
                centres[c] = members.mean(axis=0)
    return centres


def assign(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Nearest centre of each row; -1 for rows with NaN."""
    ok = np.isfinite(x).all(axis=1)
    out = np.full(len(x), -1, dtype=np.int32)
    xv = x[ok]
    d = (xv ** 2).sum(1)[:, None] - 2.0 * xv @ centres.T + (centres ** 2).sum(1)[None, :]
    out[ok] = np.argmin(d, axis=1)
    return out
