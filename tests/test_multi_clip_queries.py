"""Queries of several reference clips (a lab's examples, issue 16): fusion in the index, and an
evaluation that neither searches nor counts the clips themselves."""

from dataclasses import replace

import numpy as np
import pytest

from rmdb_runtime.motion.classify.evaluation import (TaggedRecording, choose_examples, evaluate, query_span,
                                                     score_ranking)
from rmdb_runtime.motion.classify.match_web import fused_match_regions, match_regions, subsequence_dtw
from rmdb_runtime.motion.classify.retrieval import MotionIndex, RetrievalConfig, Span, window_scores

from synthetic_motion import RATE_HZ, wave_recording

EVENTS = [150, 450, 750]


def _recordings(rng, styles_hz, persons):
    return [TaggedRecording(wave_recording(rng, 900, EVENTS, f), p, "G1", np.array(EVENTS))
            for f, p in zip(styles_hz, persons)] + \
           [TaggedRecording(wave_recording(rng, 900, []), p, "G2", np.array([300])) for p in sorted(set(persons))]


def test_a_query_of_one_clip_is_the_plain_query():
    rng = np.random.default_rng(4)
    recs = _recordings(rng, [2.0, 2.0, 3.5], ["p01", "p02", "p03"])
    idx = MotionIndex("bomf").build([r.seq for r in recs])
    a, b = query_span(recs[0].tags, 1, RATE_HZ, 900)
    q = idx.query_features(recs[0].seq, a, b)
    assert idx.query_examples([q]) == idx.query(q)
    assert idx.query_examples([q], excludes=[(0, a, b)], top=5) == idx.query(q, exclude=(0, a, b), top=5)


def test_several_clips_rank_windows_by_their_mean_score():
    rng = np.random.default_rng(5)
    recs = _recordings(rng, [2.0, 3.5, 2.0, 3.5], ["p01", "p02", "p03", "p04"])
    idx = MotionIndex("bomf", RetrievalConfig(refine=False)).build([r.seq for r in recs])
    clips = [idx.query_features(recs[k].seq, *query_span(recs[k].tags, 1, RATE_HZ, 900)) for k in (0, 1)]
    fused = idx.query_examples(clips)
    mean = np.mean([window_scores(idx.bag_, c, idx.rows_, idx.cfg.levels) for c in clips], axis=0)
    assert fused[0].score == pytest.approx(mean.max())
    assert [s.score for s in fused] == sorted((s.score for s in fused), reverse=True)


def test_clips_of_two_styles_find_both_styles_planted_waves_first():
    rng = np.random.default_rng(6)
    recs = _recordings(rng, [2.0, 3.5, 2.0, 3.5], ["p01", "p02", "p03", "p04"])
    idx = MotionIndex("bomf").build([r.seq for r in recs])
    clips = [idx.query_features(recs[k].seq, *query_span(recs[k].tags, 1, RATE_HZ, 900)) for k in (0, 1)]
    allowed = np.array([False, False, True, True] + [True] * 4)
    top6 = idx.query_examples(clips, allowed, top=6)
    found = {(s.recording, e) for s in top6 for e in EVENTS if s.start <= e < s.stop}
    assert found == {(r, e) for r in (2, 3) for e in EVENTS}


def test_dp_methods_average_the_clips_costs_at_every_end_frame():
    rng = np.random.default_rng(4)
    recs = _recordings(rng, [2.0, 3.5], ["p01", "p02"])
    idx = MotionIndex("matchweb-f").build([r.seq for r in recs])
    q1, q2 = (idx.query_features(recs[k].seq, *query_span(recs[k].tags, 1, RATE_HZ, 900)) for k in (0, 1))
    assert idx.query_examples([q1]) == idx.query(q1)
    d1, d2 = (np.ascontiguousarray(idx.recording_arrays(q, np.ones(len(q), bool), RATE_HZ)["dp"]) for q in (q1, q2))
    data = idx.recording_arrays(*idx.features(recs[2].seq), RATE_HZ)
    regions = fused_match_regions([d1, d2], data["dp"], data["valid"], min_len=len(d1) // 2)
    mean = 0.5 * (subsequence_dtw(d1, data["dp"], data["valid"])[0] + subsequence_dtw(d2, data["dp"], data["valid"])[0])
    assert len(regions) and np.allclose(regions[:, 2], mean[regions[:, 1].astype(int) - 1])
    assert np.array_equal(fused_match_regions([d1], data["dp"], data["valid"], 20),
                          match_regions(d1, data["dp"], data["valid"], 20))


def test_scoring_leaves_out_every_clip_of_a_query():
    class R:
        def __init__(self, gesture, tags, person):
            self.gesture, self.tags, self.person = gesture, np.array(tags), person
    recs = [R("G1", [100, 300], "p01"), R("G1", [50, 200], "p02"), R("G2", [100], "p02")]
    spans = [Span(1, 40, 60, 0.9),      # the second clip itself: skipped, neither hit nor false positive
             Span(0, 280, 320, 0.8), Span(1, 190, 210, 0.7), Span(2, 90, 110, 0.6)]
    s = score_ranking(spans, recs, "G1", np.ones(3, bool), own=[(0, 0), (1, 0)])
    assert s["n_true"] == 2 and s["found"] == 2
    assert s["recall_at_0fp"] == 1.0 and s["average_precision"] == 1.0
    one = score_ranking(spans, recs, "G1", np.ones(3, bool), own=(0, 0))
    assert one["n_true"] == 3 and one["average_precision"] == pytest.approx((1 + 2 / 2 + 3 / 3) / 3)


def test_examples_are_other_persons_clips_and_leave_one_person_out_searches_none_of_them():
    rng = np.random.default_rng(7)
    recs = _recordings(rng, [2.0, 2.0, 3.5, 3.5], ["p01", "p02", "p03", "p04"])
    ex = choose_examples(recs, (0, 1), 3, seed=0)
    assert ex[0] == (0, 1) and len({recs[r].person for r, _ in ex}) == 3
    assert choose_examples(recs, (0, 1), 5, seed=0) == []          # four persons: three others at most
    res = evaluate(recs, ["bomf"], per_gesture=2, seed=0, cfg=replace(RetrievalConfig(), refine_top=20),
                   protocol="leave-one-person-out", keep_queries=True, examples=3)
    assert res["examples"] == 3
    for q in res["methods"]["bomf"]["per_query"]:
        if q["gesture"] != "G1":
            continue
        clip_persons = {c["person"] for c in q["clips"]}
        assert len(clip_persons) == 3 and q["query_person"] in clip_persons
        assert not clip_persons & set(q["by_person"])                # no clip's person is searched
    with pytest.raises(ValueError, match="within-person"):
        evaluate(recs, ["bomf"], per_gesture=1, protocol="within-person", examples=2)


def test_cli_refuses_examples_it_cannot_honour_before_reading_any_data(tmp_path):
    from rmdb_runtime.cli.db import evaluate_retrieval
    from rmdb_runtime.errors import RmdbError

    with pytest.raises(RmdbError, match="--examples: 0"):
        evaluate_retrieval(f"msrc12:{tmp_path}", None, "bomf", 1, 0, examples=0)
    with pytest.raises(RmdbError, match="--examples > 1 takes clips of other persons"):
        evaluate_retrieval(f"msrc12:{tmp_path}", None, "bomf", 1, 0, protocol="within-person", examples=2)


def test_an_evaluation_that_would_make_no_query_is_refused_naming_the_flag(tmp_path):
    from rmdb_runtime.cli.db import check_queries, evaluate_retrieval
    from rmdb_runtime.errors import RmdbError

    with pytest.raises(RmdbError, match=r"--queries-per-gesture: 0 is out of range"):
        evaluate_retrieval(f"msrc12:{tmp_path}", None, "bomf", 0, 0)
    rng = np.random.default_rng(7)
    recs = _recordings(rng, [2.0, 2.0, 3.5, 3.5], ["p01", "p02", "p03", "p04"])
    check_queries(recs, 1, 0, "leave-one-person-out", 3, tmp_path)   # three others: one left to search
    # four persons, leave-one-person-out: four clips by distinct persons leave nobody to search
    with pytest.raises(RmdbError, match=r"--examples: 4 leaves no query to evaluate.*at most 3 here"):
        check_queries(recs, 1, 0, "leave-one-person-out", 4, tmp_path)
    check_queries(recs, 1, 0, "thesis", 4, tmp_path)                 # the thesis' protocol searches them
    with pytest.raises(RmdbError, match=r"--examples: 9 .*at most 4 here"):
        check_queries(recs, 1, 0, "thesis", 9, tmp_path)


def test_cli_evaluate_with_more_clips_than_persons_exits_1_with_one_line(shared_data):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "db", "evaluate",
                           "--data", f"msrc12:{shared_data / 'msrc12'}", "--persons", "p01,p03",
                           "--examples", "2", "--queries-per-gesture", "1", "--method", "bomf"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "--examples: 2 leaves no query to evaluate" in proc.stderr and "Traceback" not in proc.stderr
    assert "mAP" not in proc.stdout
