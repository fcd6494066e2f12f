"""The thesis' comparison (Table 4.1, Fig. 4.6-4.7) on MSRC-12 under three protocols.

A query is the span around one tagged action point, from the midpoint to the previous tag to
the midpoint to the next (at most 2 s each side). leave-one-person-out searches the recordings
of all other persons; within-person the query person's other recordings; thesis (4.1.3) every
recording of every person, the query's own included, with only the query span itself left
out (its window, and its action point neither a hit nor a false positive). A retrieved span is correct when it contains an action point of the
query's gesture not already claimed by a higher-ranked span; anything else is a false
positive. Per query: recall at zero false positives (the thesis' threshold "adjusted so that
no false positive is classified", set for each of its nine queries, one per gesture) (the correct spans ranked above the first
false one over the true instances: the "proportion" of Fig. 4.7) and average precision.
Two diagnostics beside them: the share of true instances within the best `refine_top` spans
(what a perfect re-ranking of the refined spans could reach), and both figures per pair of
query person and person searched, which shows when one person's style of a gesture does not
find another's at all.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import MocapError
from ..mocap.kinect_csv import read_tagstream
from ..mocap.load import LoadOptions, load_capture
from ..mocap.marker_sequence import MarkerSequence
from .retrieval import METHODS, MotionIndex, RetrievalConfig, describe

QUERY_SIDE_MAX_S = 2.0
_PERSON = re.compile(r"_(p\d+)$", re.IGNORECASE)


@dataclass
class TaggedRecording:
    seq: MarkerSequence
    person: str
    gesture: str                 # "G1".."G12"
    tags: np.ndarray             # action points, frames at the database rate


def gesture_id(label: str) -> str:
    return label.split()[0].upper()


def load_msrc12(directory: str | Path, persons: list[str] | None = None,
                opts: LoadOptions = LoadOptions(), progress=None) -> tuple[list[TaggedRecording], list]:
    directory = Path(directory)
    if not directory.is_dir():
        raise MocapError(directory, "no such directory")
    tagfiles = {p.stem.lower(): p for p in directory.glob("*") if p.suffix.lower() == ".tagstream"}
    csvs = sorted(directory.glob("*.csv"))
    wanted = {p.lower() for p in persons} if persons else None
    out, skipped = [], []
    for k, csv in enumerate(csvs):
        person = person_of(csv)
        if wanted is not None and person not in wanted:
            continue
        try:
            out.append(load_msrc12_file(csv, tagfiles.get(csv.stem.lower()), opts))
        except MocapError as exc:
            skipped.append((str(csv), str(exc)))
        if progress is not None:
            progress(k + 1, len(csvs))
    return out, skipped


def person_of(csv: str | Path) -> str:
    m = _PERSON.search(Path(csv).stem)
    return m.group(1).lower() if m else "unknown"


def load_msrc12_file(csv: str | Path, tag_path: str | Path | None, opts: LoadOptions = LoadOptions()) -> TaggedRecording:
    """One MSRC-12 recording with its tagstream's action points (frames at the database rate)."""
    csv = Path(csv)
    if tag_path is None:
        raise MocapError(csv, "no tagstream beside it")
    tags = read_tagstream(tag_path)
    if not tags:
        raise MocapError(tag_path, "no tags")
    seq = load_capture(csv, "kinect", opts)
    t0 = _first_timestamp_s(csv)
    gestures = {gesture_id(lbl) for _, lbl in tags}
    if len(gestures) != 1:
        raise MocapError(tag_path, f"one gesture per recording expected, found {sorted(gestures)}")
    frames = np.array([int(round((t - t0) * seq.rate_hz)) for t, _ in tags])
    frames = frames[(frames >= 0) & (frames < seq.n_frames)]
    return TaggedRecording(seq, person_of(csv), gestures.pop(), frames)


def _first_timestamp_s(csv: Path) -> float:
    with open(csv) as fh:
        for line in fh:
            if line.strip():
                return float(line.replace(",", " ").split()[0]) * 1e-6
    raise MocapError(csv, "empty file")


def query_span(tags: np.ndarray, k: int, rate_hz: float, n_frames: int) -> tuple[int, int]:
    side = int(round(QUERY_SIDE_MAX_S * rate_hz))
    c = int(tags[k])
    a = c - side if k == 0 else max(c - side, (int(tags[k - 1]) + c) // 2)
    b = c + side if k == len(tags) - 1 else min(c + side, (c + int(tags[k + 1])) // 2)
    return max(0, a), min(n_frames, b)


def choose_queries(recs: list[TaggedRecording], per_gesture: int, seed: int,
                   eligible: np.ndarray | None = None) -> list[tuple[int, int]]:
    """(recording, tag index) pairs: per gesture, round-robin over persons, seeded; only from
    `eligible` recordings when given."""
    rng = np.random.default_rng(seed)
    out = []
    for g in sorted({r.gesture for r in recs}, key=lambda s: int(s[1:])):
        by_person: dict[str, list[tuple[int, int]]] = {}
        for i, r in enumerate(recs):
            if r.gesture == g and (eligible is None or eligible[i]):
                by_person.setdefault(r.person, []).extend((i, k) for k in range(len(r.tags)))
        pools = [by_person[p] for p in sorted(by_person)]
        for pool in pools:
            rng.shuffle(pool)
        picked, n = [], 0
        while len(picked) < per_gesture and any(pools):
            pool = pools[n % len(pools)]
            if pool:
                picked.append(pool.pop())
            n += 1
        out.extend(picked)
    return out


def score_ranking(spans, recs: list[TaggedRecording], gesture: str, allowed: np.ndarray,
                  top_n: int = 200, own=None) -> dict:
    """Recall at zero false positives and average precision of one ranking, plus, per person
    searched, how many of their instances came before the first false positive and how many
    within the `top_n` best spans (what a perfect re-ranking of those could reach).
    `own` = (recording, tag index), or a list of them for a query of several clips, is the
    query's own action point (protocol thesis): not a true instance to find, and a span
    holding it and no other is the query, skipped."""
    truth = {i: list(r.tags) for i, r in enumerate(recs) if allowed[i] and r.gesture == gesture}
    owns = [] if own is None else ([own] if isinstance(own[0], (int, np.integer)) else list(own))
    own_frames: dict[int, list[int]] = {}
    for rec, k in owns:
        if rec in truth:
            own_frames.setdefault(rec, []).append(int(recs[rec].tags[k]))
    for rec, frames in own_frames.items():
        truth[rec] = [t for t in truth[rec] if int(t) not in frames]
        if not truth[rec]:
            del truth[rec]
    n_true = sum(len(v) for v in truth.values())
    claimed = {i: np.zeros(len(v), bool) for i, v in truth.items()}
    by_person: dict[str, dict] = {}
    for i, v in truth.items():
        row = by_person.setdefault(recs[i].person, {"n_true": 0, "before_first_fp": 0, "in_top": 0})
        row["n_true"] += len(v)
    hits, in_top, precisions, first_fp = 0, 0, [], None
    rank = 0
    for s in spans:
        correct = False
        inside = np.zeros(0, np.int64)
        if s.recording in truth:
            tags = np.asarray(truth[s.recording])
            inside = np.flatnonzero((tags >= s.start) & (tags < s.stop) & ~claimed[s.recording])
        if not len(inside) and any(s.start <= f < s.stop for f in own_frames.get(s.recording, ())):
            continue                                  # the query itself: not in the ranking
        rank += 1
        if s.recording in truth:
            if len(inside):
                centre = 0.5 * (s.start + s.stop)
                j = inside[np.argmin(np.abs(tags[inside] - centre))]
                claimed[s.recording][j] = True
                correct = True
        if correct:
            hits += 1
            precisions.append(hits / rank)
            in_top += rank <= top_n
            row = by_person[recs[s.recording].person]
            row["before_first_fp"] += first_fp is None
            row["in_top"] += rank <= top_n
        elif first_fp is None:
            first_fp = hits
        if hits == n_true:
            break
    recall0 = (hits if first_fp is None else first_fp) / n_true if n_true else 0.0
    ap = sum(precisions) / n_true if n_true else 0.0
    return {"n_true": n_true, "recall_at_0fp": recall0, "average_precision": ap, "found": hits,
            "found_in_top": in_top / n_true if n_true else 0.0, "by_person": by_person}


def plan_queries(recs: list[TaggedRecording], per_gesture: int, seed: int, protocol: str,
                 query_persons: list[str] | None = None, examples: int = 1,
                 masks: list[np.ndarray] | None = None) -> list[tuple[int, int]]:
    """The (recording, tag index) queries `evaluate` makes: only those with a true instance to
    find, by `query_persons` when given, and with `examples` > 1 only those whose gesture other
    persons performed often enough (`others_needed`); cheap, no features. `masks`: each
    recording's searched set, when the caller has them."""
    if masks is None:
        masks = [searched(recs, i, protocol) for i in range(len(recs))]
    gestures_of = np.array([r.gesture for r in recs])
    persons = np.array([r.person for r in recs])
    # a query needs a true instance to find: within one person, a second recording of its gesture;
    # under the thesis' protocol its own recording's other repetitions count
    if protocol == "thesis":
        eligible = np.array([len(r.tags) > 1 or ((gestures_of == r.gesture).sum() > 1) for r in recs])
    else:
        eligible = np.array([(m & (gestures_of == r.gesture)).any() for r, m in zip(recs, masks)])
    if query_persons is not None:
        eligible &= np.isin(persons, [p.lower() for p in query_persons])
    if examples > 1:          # a query needs other persons' clips, and (LOPO) someone left to search
        eligible &= other_persons(recs) >= others_needed(examples, protocol)
    return choose_queries(recs, per_gesture, seed, eligible)


def other_persons(recs: list[TaggedRecording]) -> np.ndarray:
    """Per recording, how many other persons performed its gesture (clips for `examples`)."""
    return np.array([len({x.person for x in recs if x.gesture == r.gesture and x.person != r.person})
                     for r in recs])


def others_needed(examples: int, protocol: str) -> int:
    """Other persons a query of `examples` clips needs: one per clip beyond its own, and under
    leave-one-person-out one more, since none of the clips' persons is searched."""
    return examples if protocol == "leave-one-person-out" else examples - 1


def max_examples(recs: list[TaggedRecording], protocol: str) -> int:
    """The largest `examples` for which some query of `recs` has clips by enough other persons."""
    most = int(other_persons(recs).max()) if recs else 0
    return most + 1 - others_needed(1, protocol)   # others_needed is examples less a constant


def choose_examples(recs: list[TaggedRecording], query: tuple[int, int], n: int, seed: int) -> list[tuple[int, int]]:
    """A query of `n` reference clips (beyond the thesis: a lab gives several): the query's own
    clip first, then one of the same gesture by each of `n` - 1 other persons (persons, their
    recording and its action point drawn by `seed` and the query). [] when too few persons
    perform the gesture."""
    ri, k = query
    g, me = recs[ri].gesture, recs[ri].person
    others = sorted({r.person for r in recs if r.gesture == g and r.person != me})
    if len(others) < n - 1:
        return []
    rng = np.random.default_rng([seed, ri, k])
    out = [(ri, k)]
    for p in rng.permutation(others)[:n - 1]:
        cand = [i for i, r in enumerate(recs) if r.gesture == g and r.person == p]
        rj = cand[int(rng.integers(len(cand)))]
        out.append((rj, int(rng.integers(len(recs[rj].tags)))))
    return out


def person_pairs(rows: list[tuple[str, dict]]) -> dict:
    """(query person, by_person) of many queries -> query person -> person searched -> the mean
    share of that person's instances before the first false positive and within the top spans.
    A pair near zero in both is a style the query does not find at all."""
    acc: dict[str, dict[str, list]] = {}
    for qp, by_person in rows:
        for tp, row in by_person.items():
            if row["n_true"]:
                acc.setdefault(qp, {}).setdefault(tp, []).append(
                    (row["before_first_fp"] / row["n_true"], row["in_top"] / row["n_true"]))
    return {qp: {tp: {"recall_at_0fp": float(np.mean([x[0] for x in v])),
                      "found_in_top": float(np.mean([x[1] for x in v]))}
                 for tp, v in sorted(d.items())} for qp, d in sorted(acc.items())}


PROTOCOLS = ("leave-one-person-out", "within-person", "thesis")


def searched(recs: list[TaggedRecording], query_rec: int, protocol: str) -> np.ndarray:
    """Which recordings a query from `query_rec` is searched in. leave-one-person-out (the
    contract): every other person's. within-person (a diagnostic, and the thesis' own case of
    one actor's long capture): the same person's other recordings, every gesture. thesis
    (4.1.3): all of them, the query's own recording included (only its span is left out)."""
    persons = np.array([r.person for r in recs])
    me = recs[query_rec].person
    if protocol == "thesis":
        return np.ones(len(recs), bool)
    if protocol == "leave-one-person-out":
        return persons != me
    if protocol == "within-person":
        out = persons == me
        out[query_rec] = False
        return out
    raise ValueError(f"unknown protocol {protocol!r}; one of {', '.join(PROTOCOLS)}")


def recording_features(recs: list[TaggedRecording], method: str, cache: dict | None = None) -> list:
    """(features, valid) of every recording for a method's kind of feature (f or p), computed
    once per kind and kept in `cache` across methods, settings and folds."""
    kind = "f" if method in ("bomf", "matchweb-f") else "p"
    cache = {} if cache is None else cache
    if kind not in cache:
        probe = MotionIndex(method)
        cache[kind] = {id(r.seq): probe.features(r.seq) for r in recs}
    else:
        missing = [r for r in recs if id(r.seq) not in cache[kind]]
        if missing:
            probe = MotionIndex(method)
            cache[kind].update({id(r.seq): probe.features(r.seq) for r in missing})
    return [cache[kind][id(r.seq)] for r in recs]


def summarise(rows: list[dict]) -> dict:
    """Per-query scores -> per-gesture means and their mean (a gesture weighs as much as any)."""
    per_g: dict[str, list[dict]] = {}
    for x in rows:
        per_g.setdefault(x["gesture"], []).append(x)
    gestures = {}
    for g, grows in sorted(per_g.items(), key=lambda kv: int(kv[0][1:])):
        gestures[g] = {"queries": len(grows),
                       "recall_at_0fp": float(np.mean([x["recall_at_0fp"] for x in grows])),
                       "average_precision": float(np.mean([x["average_precision"] for x in grows])),
                       "found_in_top": float(np.mean([x["found_in_top"] for x in grows])),
                       "persons": person_pairs([(x["query_person"], x["by_person"]) for x in grows])}
    if not gestures:
        return {"gestures": {}, "mean_recall_at_0fp": 0.0, "mean_average_precision": 0.0,
                "mean_found_in_top": 0.0, "min_recall_at_0fp": 0.0}
    return {"gestures": gestures,
            "mean_recall_at_0fp": float(np.mean([g["recall_at_0fp"] for g in gestures.values()])),
            "mean_average_precision": float(np.mean([g["average_precision"] for g in gestures.values()])),
            "mean_found_in_top": float(np.mean([g["found_in_top"] for g in gestures.values()])),
            "min_recall_at_0fp": float(min(g["recall_at_0fp"] for g in gestures.values()))}


def evaluate(recs: list[TaggedRecording], methods=METHODS, per_gesture: int = 10, seed: int = 0,
             cfg: RetrievalConfig | dict = RetrievalConfig(), progress_factory=None,
             protocol: str = "leave-one-person-out", query_persons: list[str] | None = None,
             feature_cache: dict | None = None, keep_queries: bool = False, examples: int = 1) -> dict:
    """Table 4.1 under `protocol`. `cfg` is one RetrievalConfig or one per method (a dict);
    `query_persons` limits the queries to those persons (a cross-validation's held-out ones;
    the database stays every recording in `recs`); `feature_cache` keeps features across
    calls; `keep_queries` adds each query's scores to the result. `examples` > 1 makes each
    query that many clips by distinct persons (`choose_examples`): under leave-one-person-out
    none of their persons is searched, under the thesis' protocol every clip's span is left
    out and none of their action points is a true instance."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; one of {', '.join(PROTOCOLS)}")
    if examples < 1:
        raise ValueError(f"examples must be at least 1, got {examples}")
    if examples > 1 and protocol == "within-person":
        raise ValueError("examples > 1 takes clips of other persons: not a within-person query")
    masks = [searched(recs, i, protocol) for i in range(len(recs))]
    persons = np.array([r.person for r in recs])
    queries = plan_queries(recs, per_gesture, seed, protocol, query_persons, examples, masks)
    clips = {q: choose_examples(recs, q, examples, seed) if examples > 1 else [q] for q in queries}
    frames = sum(r.seq.n_frames for r in recs)
    result = {"recordings": len(recs), "frames": int(frames), "persons": sorted(set(persons)),
              "query_persons": sorted({recs[ri].person for ri, _ in queries}),
              "protocol": protocol, "queries": len(queries), "queries_per_gesture": per_gesture,
              "seed": seed, "examples": examples,
              "examples_choice": ("the query's own clip" if examples == 1 else
                                  f"the query's own clip and one by each of {examples - 1} other persons"),
              "methods": {}}
    for method in methods:
        mcfg = cfg[method] if isinstance(cfg, dict) else cfg
        idx = MotionIndex(method, mcfg)
        feats = recording_features(recs, method, feature_cache)
        t0 = time.perf_counter()
        idx.build([r.seq for r in recs], progress_factory(f"build {method}") if progress_factory else None,
                  features=feats)
        build_s = time.perf_counter() - t0
        rows = []
        q_ms = []
        prog = progress_factory(f"query {method}") if progress_factory else None
        for n, (ri, k) in enumerate(queries):
            r = recs[ri]
            clip_spans = [(rj,) + query_span(recs[rj].tags, kj, recs[rj].seq.rate_hz, recs[rj].seq.n_frames)
                          for rj, kj in clips[(ri, k)]]
            allowed = masks[ri]
            if protocol == "leave-one-person-out":
                allowed = allowed & ~np.isin(persons, [recs[rj].person for rj, _ in clips[(ri, k)]])
            excludes = clip_spans if protocol == "thesis" else []
            t1 = time.perf_counter()
            spans = idx.query_examples([feats[rj][0][a:b] for rj, a, b in clip_spans], allowed, excludes=excludes)
            q_ms.append(1e3 * (time.perf_counter() - t1))
            scored = score_ranking(spans, recs, r.gesture, allowed, mcfg.refine_top,
                                   own=clips[(ri, k)] if protocol == "thesis" else None)
            scored.update(query_person=r.person, gesture=r.gesture, recording=r.seq.source, tag=int(r.tags[k]),
                          clips=[{"recording": recs[rj].seq.source, "person": recs[rj].person, "start": a, "stop": b}
                                 for rj, a, b in clip_spans])
            rows.append(scored)
            if prog:
                prog(n + 1, len(queries))
        out = summarise(rows)
        out.update({
            "config": describe(method, mcfg),
            "top_n": mcfg.refine_top,
            "build_s": build_s,
            "build_frames_per_s": frames / build_s,
            "build_note": "features precomputed once per evaluation; build_s is codebooks, windows and DP features",
            "query_ms": ({"p50": float(np.percentile(q_ms, 50)), "p95": float(np.percentile(q_ms, 95))}
                         if q_ms else {"p50": 0.0, "p95": 0.0}),
        })
        if keep_queries:
            out["per_query"] = [{k: v for k, v in x.items() if k != "by_person"} | {"by_person": x["by_person"]}
                                for x in rows]
        result["methods"][method] = out
    return result
