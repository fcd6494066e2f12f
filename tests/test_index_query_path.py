"""The persistent index's query path: the window scan gives eq. 3.9 bit for bit, what a query
keeps is its own span, not the capture it was cut from, and a query reads the DP features and
window meta it needs by copy, so none of their mapped pages stay in the process."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from rmdb_runtime.motion.classify.bag_of_features import intersection_scores_quantised, pyramid_weights
from rmdb_runtime.motion.classify.evaluation import load_msrc12, query_span
from rmdb_runtime.motion.classify.retrieval import MotionIndex
from rmdb_runtime.errors import RmdbError
from rmdb_runtime.motiondb.index import _ArrayFile, build_index, open_index

from synthetic_motion import RATE_HZ, wave_recording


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


def _mapped_kb(path: Path) -> int:
    """Resident kB of this process's mappings of `path` (/proc/self/smaps)."""
    total, inside = 0, False
    for line in open("/proc/self/smaps"):
        head = line.split()
        if head and "-" in head[0] and len(head) >= 5:          # a mapping's first line
            inside = len(head) >= 6 and head[-1] == str(path)
        elif inside and head[0] == "Rss:":
            total += int(head[1])
    return total


@pytest.mark.data
def test_a_query_leaves_no_mapped_dp_or_meta_pages_resident(shared_data, tmp_path):
    d = tmp_path / "two"
    d.mkdir()
    for stem in ("P1_2_7_p08", "P1_2_1_p08"):
        for ext in (".csv", ".tagstream"):
            shutil.copy(shared_data / "msrc12" / f"{stem}{ext}", d)
    build_index(f"msrc12:{d}", tmp_path / "idx", jobs=1)
    pi = open_index(tmp_path / "idx")
    names = pi.manifest["arrays"]
    recs, _ = load_msrc12(d)
    fresh = MotionIndex("bomf").build([r.seq for r in recs])
    pi.release_pages()
    for k in (1, 3):
        q = fresh.query_features(recs[0].seq, *query_span(recs[0].tags, k, RATE_HZ, recs[0].seq.n_frames))
        assert pi.index.query(q, top=10) == fresh.query(q, top=10)     # not pi.query: no madvise after it
        for key in ("dp", "valid", "meta"):
            assert _mapped_kb((tmp_path / "idx" / names[key]).resolve()) == 0, key


@pytest.mark.parametrize("dtype, width", [(np.int64, 3), (np.float32, 21), (bool, None)])
def test_array_file_reads_what_numpy_loads(tmp_path, dtype, width):
    rng = np.random.default_rng(7)
    shape = (1003,) if width is None else (1003, width)
    arr = (rng.random(shape) > 0.5) if dtype is bool else (rng.random(shape) * 1e6).astype(dtype)
    np.save(tmp_path / "a.npy", arr)
    f = _ArrayFile(tmp_path / "a.npy")
    rows = rng.choice(len(arr), 300, replace=False)               # any order, several chunks
    assert np.array_equal(f.take(rows, chunk_rows=17), arr[rows])
    assert f.take(rows[:0], chunk_rows=17).shape == (0,) + arr.shape[1:]
    starts, lengths = np.array([0, 990, 400, 400]), np.array([5, 13, 0, 60])
    assert np.array_equal(f.ranges(starts, lengths), np.concatenate([arr[a:a + n] for a, n in zip(starts, lengths)]))
    with open(tmp_path / "a.npy", "r+b") as fh:                   # a truncated file is named
        fh.truncate(fh.seek(0, 2) - 64)
    with pytest.raises(RmdbError, match="a.npy: rows .* end early"):
        f.ranges(np.array([990]), np.array([13]))
