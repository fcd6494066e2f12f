"""The persistent index's query path: the window scan gives eq. 3.9 bit for bit, and what a
query keeps is its own span, not the capture it was cut from."""

import numpy as np
import pytest

from rmdb_runtime.motion.classify.bag_of_features import intersection_scores_quantised, pyramid_weights
from rmdb_runtime.motion.classify.retrieval import MotionIndex

from synthetic_motion import wave_recording


def _eq39_on_integer_minima(query: np.ndarray, rows: np.ndarray, levels: int, n_bins: int) -> np.ndarray:
    """Eq. 3.9 on uint8 shares written out in numpy, in the kernel's order of float operations:
    per level the integer sum of minima, times weight / the query's own level total."""
    cols = [0] + [n_bins * (2 ** (lev + 1) - 1) for lev in range(levels + 1)]
    total = np.zeros(len(rows))
    for lev, weight in enumerate(pyramid_weights(levels)):
        a, b = cols[lev], cols[lev + 1]
        denom = int(query[a:b].astype(np.int64).sum())
        scale = weight / denom if denom > 0 else 0.0
        total = total + scale * np.minimum(query[a:b], rows[:, a:b]).sum(axis=1, dtype=np.int64)
    return total


@pytest.mark.parametrize("levels, n_bins", [(0, 4), (1, 12), (2, 30), (2, 60), (3, 7)])
def test_window_scan_is_eq39_bit_for_bit(levels, n_bins):
    rng = np.random.default_rng(levels * 100 + n_bins)
    width = (2 ** (levels + 1) - 1) * n_bins
    rows = rng.integers(0, 256, size=(997, width), dtype=np.uint8)
    rows[::7] = rng.integers(0, 3, size=(len(rows[::7]), width), dtype=np.uint8)   # small shares too
    for query in (rows[5].copy(), rng.integers(0, 256, width, dtype=np.uint8)):
        got = intersection_scores_quantised(query, rows, levels, n_bins)
        assert np.array_equal(got, _eq39_on_integer_minima(query, rows, levels, n_bins))
    empty_top = rows[11].copy()
    empty_top[(2 ** levels - 1) * n_bins:] = 0        # a query with an empty finest level scores it 0
    assert np.array_equal(intersection_scores_quantised(empty_top, rows, levels, n_bins),
                          _eq39_on_integer_minima(empty_top, rows, levels, n_bins))


def test_query_features_own_their_span_and_not_the_whole_capture():
    rng = np.random.default_rng(3)
    seq = wave_recording(rng, 900, [150, 450])
    idx = MotionIndex("bomf")
    whole, _ = idx.features(seq)
    q = idx.query_features(seq, 120, 180)
    assert q.base is None and q.flags.owndata and q.nbytes == 60 * whole.shape[1] * whole.itemsize
    assert np.array_equal(q, whole[120:180], equal_nan=True)
