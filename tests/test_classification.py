"""Features, Bag-of-motion-features, DP matching and retrieval (thesis 3.3-3.4, 4.1)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from rmdb_runtime.motion.classify.bag_of_features import (
    BagOfFeatures, Factor, cumulative_counts, intersection_scores, pyramid_histograms, pyramid_weights)
from rmdb_runtime.motion.classify.evaluation import (choose_queries, evaluate, load_msrc12, person_pairs, query_span,
                                                     score_ranking, searched)
from rmdb_runtime.motion.classify.features import motion_features, movement_spectra
from rmdb_runtime.motion.classify.match_web import match_regions, refine_span, subsequence_dtw
from rmdb_runtime.motion.classify.retrieval import MotionIndex, RetrievalConfig, Span
from rmdb_runtime.motion.classify.wavelet import log_frequencies, morlet_cwt_power, scales_for_frequencies
from rmdb_runtime.motion.mocap import MarkerSequence

from synthetic_motion import RATE_HZ, marker_sequence, wave_recording



@pytest.mark.parametrize("f0_hz", [0.4, 0.9, 1.7, 3.3, 6.0])
def test_cwt_of_a_sine_peaks_at_its_scale(f0_hz):
    freqs = log_frequencies(0.25, 7.5, 40)
    t = np.arange(900) / RATE_HZ
    power = morlet_cwt_power(np.sin(2 * np.pi * f0_hz * t)[:, None], RATE_HZ, scales_for_frequencies(freqs))
    peak = power[200:700].mean(axis=0).argmax()
    assert peak == np.abs(np.log(freqs / f0_hz)).argmin()


def test_feature_is_129_d_and_independent_of_the_marker_count():
    rng = np.random.default_rng(0)
    t = np.arange(300) / RATE_HZ
    p = 0.05 * rng.normal(size=(1, 6, 3)) + np.zeros((300, 6, 3))
    p[:, 3, 1] += 0.2 * np.sin(2 * np.pi * 1.5 * t)           # the left hand waves
    f, valid = motion_features(marker_sequence(p))
    assert f.shape == (300, 129) and valid.all()
    # the same motion seen by twice the markers (each duplicated) gives the same spectra
    p2 = np.concatenate([p, p], axis=1)
    names = tuple(f"m{k}" for k in range(12))
    subsets = {"torso": (names[0], names[1], names[6], names[7]), "arm_l": (names[2], names[3], names[8], names[9]),
               "arm_r": (names[4], names[5], names[10], names[11])}
    seq2 = MarkerSequence(p2, RATE_HZ, names, subsets=subsets, end_effectors=(names[1], names[3], names[5]))
    assert np.allclose(movement_spectra(seq2), movement_spectra(marker_sequence(p)), rtol=1e-4, atol=1e-7)
    m = movement_spectra(marker_sequence(p))
    assert m[100:200, 1].mean() > 10 * m[100:200, 2].mean()     # left arm moves, right does not


def test_histogram_intersection_of_a_motion_with_itself_is_one():
    rng = np.random.default_rng(1)
    codes = np.stack([rng.integers(0, 4, 200), 4 + rng.integers(0, 6, 200)], axis=1).astype(np.int32)
    cum = cumulative_counts(codes, 10)
    rows = pyramid_histograms(cum, np.array([0, 50, 120]), np.array([90, 110, 200]), levels=2)
    assert rows.shape == (3, 7 * 10)
    for k in range(3):
        assert intersection_scores(rows[k], rows, 2, 10)[k] == pytest.approx(1.0)
    other = pyramid_histograms(cumulative_counts(np.stack([np.full(50, 0), np.full(50, 4)], 1).astype(np.int32), 10),
                               np.array([0]), np.array([50]), 2)[0]
    disjoint = pyramid_histograms(cumulative_counts(np.stack([np.full(50, 1), np.full(50, 5)], 1).astype(np.int32), 10),
                                  np.array([0]), np.array([50]), 2)
    assert intersection_scores(other, disjoint, 2, 10)[0] == pytest.approx(0.0)
    assert pyramid_weights(2).tolist() == [0.25, 0.25, 0.5]            # eq. 3.9, L = 2


def test_temporal_pyramid_tells_a_motion_from_its_reverse():
    codes = np.repeat(np.arange(4), 25)[:, None].astype(np.int32)    # a, b, c, d in order
    fwd = pyramid_histograms(cumulative_counts(codes, 4), np.array([0]), np.array([100]), 2)[0]
    rev = pyramid_histograms(cumulative_counts(codes[::-1].copy(), 4), np.array([0]), np.array([100]), 2)
    flat = pyramid_histograms(cumulative_counts(codes[::-1].copy(), 4), np.array([0]), np.array([100]), 0)
    assert intersection_scores(fwd[:4], flat, 0, 4)[0] == pytest.approx(1.0)   # level 0 alone: equal
    assert intersection_scores(fwd, rev, 2, 4)[0] < 0.5                        # the pyramid: not


def test_dp_matching_finds_a_planted_time_stretched_subsequence():
    rng = np.random.default_rng(2)
    query = np.cumsum(rng.normal(size=(40, 3)), axis=0)
    data = np.cumsum(rng.normal(size=(600, 3)), axis=0)
    stretched = np.array([np.interp(np.linspace(0, 39, 55), np.arange(40), query[:, k]) for k in range(3)]).T
    data[400:455] = stretched
    regions = match_regions(query, data, np.ones(600, bool), min_len=20)
    start, stop, _ = regions[0]
    assert abs(start - 400) <= 2 and abs(stop - 455) <= 2
    a, b, _ = refine_span(query, data, np.ones(600, bool), 390, 470, margin=15, min_len=20)
    assert abs(a - 400) <= 2 and abs(b - 455) <= 2
    valid = np.ones(600, bool)
    valid[415:425] = False                                              # untracked run: no path through
    cost, _ = subsequence_dtw(query, data, valid)
    assert cost[454] > regions[0][2]


def test_codebooks_save_and_load_without_pickle(tmp_path):
    rng = np.random.default_rng(3)
    feats = [rng.normal(size=(500, 8)) for _ in range(3)]
    bag = BagOfFeatures([Factor("a", 0, 5, 4), Factor("b", 5, 8, 6)], levels=2, seed=7).fit(feats)
    path = tmp_path / "codebook.npz"
    bag.save(path)
    with np.load(path, allow_pickle=False) as z:
        assert "codebook_0" in z
    loaded = BagOfFeatures.load(path)
    x = rng.normal(size=(100, 8))
    x[5] = np.nan
    assert np.array_equal(loaded.transform(x), bag.transform(x))
    assert (loaded.transform(x)[5] == -1).all()


def test_bag_of_motion_features_retrieves_planted_gestures_first():
    rng = np.random.default_rng(4)
    waves = [wave_recording(rng, 900, [150, 450, 750], 2.0) for _ in range(2)]
    others = [wave_recording(rng, 900, [], 2.0) for _ in range(2)]
    idx = MotionIndex("bomf", RetrievalConfig(refine=True)).build(waves + others)
    q = idx.query_features(waves[0], 120, 180)
    spans = idx.query(q, allowed=np.array([False, True, True, True]))
    top3 = sorted((s.recording, s.start, s.stop) for s in spans[:3])
    assert all(r == 1 for r, _, _ in top3)
    for (_, a, b), e in zip(top3, [150, 450, 750]):
        assert a <= e < b


def test_query_expansion_reorders_the_refined_spans_and_keeps_planted_gestures_first():
    from dataclasses import replace

    rng = np.random.default_rng(4)
    waves = [wave_recording(rng, 900, [150, 450, 750], 2.0) for _ in range(3)]
    others = [wave_recording(rng, 900, [], 2.0) for _ in range(2)]
    plain = MotionIndex("bomf", RetrievalConfig()).build(waves + others)
    q = plain.query_features(waves[0], 120, 180)
    allowed = np.array([False, True, True, True, True])
    base = plain.query(q, allowed)
    plain.cfg = replace(plain.cfg, expand=2)
    expanded = plain.query(q, allowed)
    key = lambda s: (s.recording, s.start, s.stop)          # noqa: E731
    head = plain.cfg.refine_top
    assert sorted(map(key, expanded[:head])) == sorted(map(key, base[:head]))   # same spans, new order
    top6 = expanded[:6]
    assert all(s.recording in (1, 2) for s in top6)        # the six planted waves come first
    assert all(a <= e < b for (_, a, b), e in zip(sorted(map(key, top6)), [150, 450, 750] * 2))


def test_scoring_claims_each_action_point_once():
    class R:
        def __init__(self, gesture, tags, person):
            self.gesture, self.tags, self.person = gesture, np.array(tags), person
    recs = [R("G1", [100, 300], "p01"), R("G2", [100], "p01"), R("G1", [50], "p02")]
    allowed = np.array([True, True, True])
    spans = [Span(0, 80, 120, 0.9), Span(0, 90, 130, 0.8), Span(1, 80, 120, 0.7), Span(0, 280, 320, 0.6),
             Span(2, 40, 60, 0.5)]
    s = score_ranking(spans, recs, "G1", allowed, top_n=4)
    assert s["n_true"] == 3 and s["found"] == 3
    assert s["recall_at_0fp"] == pytest.approx(1 / 3)        # second span re-claims: a false positive
    assert s["average_precision"] == pytest.approx((1 / 1 + 2 / 4 + 3 / 5) / 3)
    assert s["found_in_top"] == pytest.approx(2 / 3)          # the p02 hit is ranked fifth
    assert s["by_person"] == {"p01": {"n_true": 2, "before_first_fp": 1, "in_top": 2},
                              "p02": {"n_true": 1, "before_first_fp": 0, "in_top": 0}}
    pairs = person_pairs([("p03", s["by_person"])])
    assert pairs["p03"]["p01"] == {"recall_at_0fp": 0.5, "found_in_top": 1.0}
    assert pairs["p03"]["p02"] == {"recall_at_0fp": 0.0, "found_in_top": 0.0}
    assert query_span(np.array([100, 160, 400]), 1, RATE_HZ, 500) == (130, 220)


@pytest.mark.data
def test_leave_one_person_out_retrieval_on_msrc12_beats_chance(shared_data):
    recs, skipped = load_msrc12(shared_data / "msrc12", ["p01", "p03"])
    assert not skipped and len({r.person for r in recs}) == 2
    result = evaluate(recs, ["bomf"], per_gesture=1, seed=0)
    m = result["methods"]["bomf"]
    assert set(m["gestures"]) == {f"G{k}" for k in range(1, 13)}
    # one gesture in twelve: a random ranking has an average precision near 1/12
    assert m["mean_average_precision"] > 2.0 / 12
    assert 0.0 <= m["min_recall_at_0fp"] <= m["mean_recall_at_0fp"] <= 1.0
    pairs = m["gestures"]["G1"]["persons"]          # the one query's person searched the other's
    (qp, row), = pairs.items()
    assert set(row) == {"p01", "p03"} - {qp}
    assert all(0.0 <= v <= 1.0 for qp in pairs.values() for row in qp.values() for v in row.values())


def test_within_person_protocol_searches_only_the_query_persons_other_recordings():
    class R:
        def __init__(self, person, gesture):
            self.person, self.gesture, self.tags = person, gesture, np.array([10, 40])
    recs = [R("p01", "G1"), R("p01", "G1"), R("p01", "G2"), R("p02", "G1"), R("p02", "G2")]
    assert searched(recs, 0, "within-person").tolist() == [False, True, True, False, False]
    assert searched(recs, 0, "leave-one-person-out").tolist() == [False, False, False, True, True]
    with pytest.raises(ValueError, match="protocol"):
        searched(recs, 0, "everything")
    # p02 has one G1 recording: within one person it has nothing to find, so it is never a query
    eligible = np.array([True, True, False, False, False])
    qs = choose_queries(recs, 4, 0, eligible)
    assert {ri for ri, _ in qs} == {0, 1} and len(qs) == 4


@pytest.mark.data
def test_cli_query_across_capture_systems_and_plots(shared_data, tmp_path):
    data = tmp_path / "kinect"
    data.mkdir()
    for stem in ("P1_2_7_p08", "P1_2_1_p08"):       # a bow recording and a lift-arms recording
        for ext in (".csv", ".tagstream"):
            src = next((shared_data / "msrc12").glob(stem + ext))
            (data / src.name).write_bytes(src.read_bytes())
    out = tmp_path / "q.json"
    bvh = shared_data / "bandai/set1/dataset-1_bow_normal_001.bvh"
    run = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "db", "query", "--data", f"msrc12:{data}",
                          "--query", f"bvh:{bvh}@0.5-3.5", "--top", "5", "--json", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    assert result["query"]["skeleton"] == "bandai-bvh" and len(result["spans"]) == 5
    assert all(s["gesture"] in ("G7", "G1") for s in result["spans"])
    png = tmp_path / "scalogram.png"
    run = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "plot", "scalogram", str(bvh), "--out", str(png)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "db", "evaluate", "--data", f"msrc12:{data}",
                          "--persons", "pX", "--json", str(tmp_path / "e.json")], capture_output=True, text=True)
    assert bad.returncode == 1 and "--persons" in bad.stderr
