"""The thesis' protocol (4.1.3), the shared assignment switch, and the persistent index:
round trip, equality with a fresh build, adding a file."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from rmdb_runtime.errors import RmdbError
from rmdb_runtime.motion.classify.match_web import subsequence_dtw
from rmdb_runtime.motion.classify.evaluation import TaggedRecording, load_msrc12, query_span, score_ranking, searched
from rmdb_runtime.motion.classify.retrieval import MotionIndex, RetrievalConfig, describe
from rmdb_runtime.motiondb.index import add_to_index, build_index, check_index_covers, open_index

from synthetic_motion import RATE_HZ, wave_recording

EVENTS = [150, 450, 750]


def test_thesis_protocol_searches_everyone_and_leaves_out_only_the_query_span():
    rng = np.random.default_rng(4)
    recs = [TaggedRecording(wave_recording(rng, 900, EVENTS), "p01", "G1", np.array(EVENTS)),
            TaggedRecording(wave_recording(rng, 900, EVENTS), "p02", "G1", np.array(EVENTS)),
            TaggedRecording(wave_recording(rng, 900, []), "p02", "G2", np.array([300]))]
    assert searched(recs, 0, "thesis").tolist() == [True, True, True]     # the query's own recording too
    idx = MotionIndex("bomf").build([r.seq for r in recs])
    a, b = query_span(recs[0].tags, 1, RATE_HZ, 900)
    q = idx.query_features(recs[0].seq, a, b)
    assert idx.query(q)[0].recording == 0 and idx.query(q)[0].start == a    # unexcluded: itself, first
    spans = idx.query(q, exclude=(0, a, b))
    for s in spans:
        inter = min(s.stop, b) - max(s.start, a)
        assert s.recording != 0 or inter < 0.5 * min(s.stop - s.start, b - a)
    scored = score_ranking(spans, recs, "G1", np.ones(3, bool), own=(0, 1))
    # the query's own action point is not counted; its neighbours in the same recording are
    assert scored["n_true"] == 5 and scored["by_person"]["p01"]["n_true"] == 2
    assert scored["recall_at_0fp"] == 1.0
    top5 = {(s.recording, e) for s in spans[:5] for e in EVENTS if s.start <= e < s.stop}
    assert {(0, 150), (0, 750), (1, 150), (1, 450), (1, 750)} <= top5


def test_assignment_is_one_switch_for_every_histogram_method_and_is_recorded():
    hard = RetrievalConfig().with_assignment("hard")
    soft = RetrievalConfig().with_assignment("soft", 3.0)
    assert (hard.soft, hard.soft_p, soft.soft, soft.soft_p) == (0.0, 0.0, 3.0, 3.0)
    for method in ("bomf", "bof-p"):
        assert describe(method, hard)["effective"]["assignment"] == "hard"
        assert describe(method, soft)["effective"] == describe(method, soft)["effective"] | {"soft_width": 3.0}
    d = describe("bomf", RetrievalConfig())
    assert d["effective"]["k"]["total"] == 30 and d["window_s"] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert {"refine_top", "levels", "soft", "soft_p", "expand"} <= set(d)
    with pytest.raises(ValueError, match="assignment"):
        RetrievalConfig().with_assignment("fuzzy")


def _copy(shared_data, tmp_path, stems, name):
    d = tmp_path / name
    d.mkdir()
    for stem in stems:
        for ext in (".csv", ".tagstream"):
            shutil.copy(shared_data / "msrc12" / f"{stem}{ext}", d)
    return d


@pytest.mark.data
def test_index_round_trips_and_answers_as_a_fresh_build_does(shared_data, tmp_path):
    d = _copy(shared_data, tmp_path, ["P1_2_7_p08", "P1_2_1_p08", "P1_2_7_p04"], "three")
    built = build_index(f"msrc12:{d}", tmp_path / "idx", jobs=2)
    assert built["recordings"] == 3 and built["cache_hits"] == 0
    pi = open_index(tmp_path / "idx")
    assert isinstance(pi.index.rows_, np.memmap) and isinstance(pi.index.dp_all_, np.memmap)
    assert len(pi.maps) == 3      # dp, valid, meta: their touched pages are handed back after each query
    chunked = open_index(tmp_path / "idx", resident_rows_mb=0.0)    # rows scanned chunk by chunk
    chunked.index.row_chunk_ = 1000
    assert not chunked.index.rows_.flags.writeable and not chunked.index.rows_.flags.owndata
    recs, _ = load_msrc12(d)
    fresh = MotionIndex("bomf").build([r.seq for r in recs])
    assert np.array_equal(np.asarray(pi.index.rows_), fresh.rows_)
    assert np.array_equal(np.asarray(pi.index.dp_all_), fresh.dp_all_)
    assert [r["gesture"] for r in pi.recordings] == [r.gesture for r in recs]
    for ri, k in ((0, 2), (2, 4)):
        a, b = query_span(recs[ri].tags, k, RATE_HZ, recs[ri].seq.n_frames)
        q = fresh.query_features(recs[ri].seq, a, b)
        assert pi.query(q) == fresh.query(q) == chunked.query(q)
        assert pi.query(q, top=5) == fresh.query(q)[:5]          # a short list is the long one's head
        assert chunked.query(q, top=5) == fresh.query(q)[:5]     # chunks copied, suppression stopped early
    again = build_index(f"msrc12:{d}", tmp_path / "idx", jobs=1)       # unchanged files: cache hits
    assert again["cache_hits"] == 3
    (tmp_path / "idx" / "manifest.json").write_text('{"version": 1, "method": "bomf"')
    with pytest.raises(RmdbError, match="manifest.json: line 1"):
        open_index(tmp_path / "idx")


@pytest.mark.data
def test_adding_a_file_equals_rebuilding_with_the_same_model(shared_data, tmp_path):
    first = _copy(shared_data, tmp_path, ["P1_2_7_p08", "P1_2_1_p08"], "first")
    extra = _copy(shared_data, tmp_path, ["P1_2_7_p04"], "extra")
    build_index(f"msrc12:{first}", tmp_path / "grown", jobs=1)
    added = add_to_index(tmp_path / "grown", f"msrc12:{extra / 'P1_2_7_p04.csv'}", jobs=1)
    assert added["added"] == 1
    again = add_to_index(tmp_path / "grown", f"msrc12:{extra}", jobs=1)
    assert again["added"] == 0 and "already in the index" in again["skipped"][0]["reason"]
    build_index([f"msrc12:{first}", f"msrc12:{extra}"], tmp_path / "rebuilt", jobs=1,
                model_from=tmp_path / "grown")
    grown, rebuilt = open_index(tmp_path / "grown"), open_index(tmp_path / "rebuilt")
    for name in ("rows_", "meta_", "dp_all_", "valid_all_", "rec_offset_", "rec_len_"):
        assert np.array_equal(np.asarray(getattr(grown.index, name)), np.asarray(getattr(rebuilt.index, name))), name
    strip = lambda rs: [{k: v for k, v in r.items() if k != "file"} for r in rs]   # noqa: E731
    assert strip(grown.recordings) == strip(rebuilt.recordings)
    recs, _ = load_msrc12(extra)
    q = rebuilt.index.query_features(recs[0].seq, *query_span(recs[0].tags, 3, RATE_HZ, recs[0].seq.n_frames))
    assert grown.query(q) == rebuilt.query(q)
    assert len(list((tmp_path / "grown").glob("rows.*.npy"))) == 1      # the old generation is gone
    # `rmdb db build --index`: the index must hold exactly the build's captures
    files = sorted(str(p.resolve()) for p in first.glob("*.csv")) + [str((extra / "P1_2_7_p04.csv").resolve())]
    assert check_index_covers(grown, files) is grown
    with pytest.raises(RmdbError, match="missing"):
        check_index_covers(grown, files[:2] + [str(tmp_path / "other.csv")])


@pytest.mark.data
def test_cli_index_then_query_from_the_index(shared_data, tmp_path):
    d = _copy(shared_data, tmp_path, ["P1_2_7_p08", "P1_2_1_p08"], "two")
    run = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "db", "index", "--data", f"msrc12:{d}",
                          "--out", str(tmp_path / "idx"), "--jobs", "1", "--json", str(tmp_path / "b.json")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert json.loads((tmp_path / "b.json").read_text())["recordings"] == 2
    bvh = shared_data / "bandai/set1/dataset-1_bow_normal_001.bvh"
    run = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "db", "query", "--index", str(tmp_path / "idx"),
                          "--query", f"bvh:{bvh}@0.5-3.5", "--top", "3", "--json", str(tmp_path / "q.json")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    result = json.loads((tmp_path / "q.json").read_text())
    assert len(result["spans"]) == 3 and all(s["gesture"] in ("G7", "G1") for s in result["spans"])
    assert result["config"]["effective"]["assignment"] == "soft"
    bad = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "db", "query", "--index", str(tmp_path),
                          "--query", f"bvh:{bvh}"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1 and "not an index" in bad.stderr


def _dtw_frame_by_frame(query, data, valid):
    """The DP of subsequence_dtw written plainly, one frame distance at a time (the oracle for
    the vectorised kernel: same float32 differences, float64 sums, same tie order)."""
    n, m = len(query), len(data)
    cost, length, start = np.full((n, m), np.inf), np.zeros((n, m), int), np.zeros((n, m), int)
    for i in range(n):
        for j in range(m):
            if not valid[j]:
                continue
            c = np.float64(0.0)          # numba sums float32 squares in float64
            for k in range(query.shape[1]):
                diff = query[i, k] - data[j, k]
                c += diff * diff
            c = np.sqrt(c)
            if i == 0:
                cost[i, j], length[i, j], start[i, j] = c, 1, j
                continue
            best, blen, bst = np.inf, 0, 0
            for di, dj in ((1, 1), (1, 2), (2, 1)):
                if i >= di and j >= dj and cost[i - di, j - dj] < best:
                    best, blen, bst = cost[i - di, j - dj], length[i - di, j - dj], start[i - di, j - dj]
            cost[i, j], length[i, j], start[i, j] = best + c, blen + 1, bst
    finite = np.isfinite(cost[-1])
    return np.where(finite, cost[-1] / np.maximum(length[-1], 1), np.inf), start[-1], finite


def test_vectorised_dtw_is_bit_for_bit_the_frame_by_frame_dp():
    rng = np.random.default_rng(3)
    for n, m in ((9, 40), (14, 33)):
        query = rng.normal(size=(n, 5)).astype(np.float32)
        data = rng.normal(size=(m, 5)).astype(np.float32)
        valid = rng.random(m) > 0.15
        cost, start = subsequence_dtw(query, data, valid)
        want_cost, want_start, finite = _dtw_frame_by_frame(query, data, valid)
        assert np.array_equal(cost, want_cost)                     # exact, not within a tolerance
        assert np.array_equal(start[finite], want_start[finite]) and finite.any()


def test_kmeans_centre_sums_in_one_pass_are_the_per_column_bincounts():
    from rmdb_runtime.motion.classify import kmeans as km

    rng = np.random.default_rng(5)
    x = rng.normal(size=(5000, 7)) * np.array([1.0, 10.0, 1e-3, 1e3, 1.0, 2.0, 3.0])
    labels = rng.integers(0, 6, size=len(x))
    want = np.stack([np.bincount(labels, weights=x[:, d], minlength=6) for d in range(x.shape[1])], axis=1)
    assert np.array_equal(km._centre_sums(x, labels, 6), want)      # bit for bit, not within a tolerance
