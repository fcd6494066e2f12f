"""`rmdb db evaluate|query|build|info|retarget|codebook`: the motion database and the
classification pipeline from the command line. The numerics stay in motion/ and
motiondb/; this file parses options, calls them and prints."""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path

from ..paths import shipped
from ..errors import RmdbError
from .options import load_config
from .output import add_json_option, emit_json

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = Path(os.environ.get("RMDB_SHARED_DATA", REPO.parent / "shared" / "data"))
BUILD_SPEC = shipped("database") / "build.yaml"   # the checkout's, or the wheel's packaged copy
QUERY_METHODS = ("bomf", "matchweb-p", "matchweb-f", "bof-p")   # retrieval.METHODS (a test keeps them equal)

_PERSON_RANGE = re.compile(r"^p(\d+)-p?(\d+)$", re.IGNORECASE)


def parse_persons(text: str | None) -> list[str] | None:
    """'p01,p03-p05' -> ['p01', 'p03', 'p04', 'p05']."""
    if not text:
        return None
    out = []
    for part in text.split(","):
        part = part.strip()
        m = _PERSON_RANGE.match(part)
        if m:
            a, b = int(m.group(1)), int(m.group(2))
            width = len(m.group(1))
            out.extend(f"p{k:0{width}d}" for k in range(a, b + 1))
        elif re.fullmatch(r"p\d+", part, re.IGNORECASE):
            out.append(part.lower())
        else:
            raise RmdbError(f"--persons: {part!r} is not a person id like p01 or a range like p03-p05")
    return out


def parse_methods(text: str | None) -> list[str]:
    from ..motion.classify.retrieval import METHODS

    if not text or text == "all":
        return list(METHODS)
    methods = [m.strip() for m in text.split(",")]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise RmdbError(f"--method: unknown {bad}; one of {', '.join(METHODS)} (comma-separated) or all")
    return methods


# ---- the pipeline's three entry points -----------------------------------------------------------
def evaluate_retrieval(data: str, persons: str | None, method: str | None, per_gesture: int, seed: int,
                       refine: bool = True, k_m: int | None = None, k_a: int | None = None,
                       levels: int | None = None, expand: int | None = None,
                       protocol: str = "leave-one-person-out", assignment: str | None = None,
                       soft_width: float = 5.0, cross_validate: bool = False, examples: int = 1) -> dict:
    from dataclasses import replace

    from ..motion.classify.cross_validation import nested_person_cv
    from ..motion.classify.evaluation import evaluate, load_msrc12
    from ..motion.classify.retrieval import RetrievalConfig
    from ..motion.mocap.load import parse_source
    from ..progress import Progress

    fmt, directory = parse_source(data)
    if fmt != "msrc12":
        raise RmdbError(f"--data: evaluation needs tagged recordings, msrc12:DIR (got {fmt}:)")
    if examples < 1:
        raise RmdbError(f"--examples: {examples} is out of range (at least 1)")
    if examples > 1 and protocol == "within-person":
        raise RmdbError("--examples > 1 takes clips of other persons: use --protocol leave-one-person-out or thesis")
    if per_gesture < 1:
        raise RmdbError(f"--queries-per-gesture: {per_gesture} is out of range (at least 1)")
    t0 = time.perf_counter()
    recs, skipped = load_msrc12(directory, parse_persons(persons), progress=Progress("load"))
    load_s = time.perf_counter() - t0
    if protocol == "leave-one-person-out" and len({r.person for r in recs}) < 2:
        raise RmdbError(f"{directory}: leave-one-person-out needs recordings of two or more persons")
    check_queries(recs, per_gesture, seed, protocol, examples, directory)
    cfg = replace(RetrievalConfig(), seed=seed, refine=refine)
    for key, value in (("k_m", k_m), ("k_a", k_a), ("levels", levels), ("expand", expand)):
        if value is not None:
            if value < (0 if key in ("levels", "expand") else 1):
                raise RmdbError(f"--{key.replace('_', '-')}: {value} is out of range")
            cfg = replace(cfg, **{key: value})
    if assignment is not None:
        try:
            cfg = cfg.with_assignment(assignment, soft_width)
        except ValueError as exc:
            raise RmdbError(f"--assignment/--soft-width: {exc}") from None
    methods = parse_methods(method)
    if cross_validate:
        cache: dict = {}
        result = {"protocol": protocol, "data": str(directory), "recordings": len(recs),
                  "frames": int(sum(r.seq.n_frames for r in recs)), "persons": sorted({r.person for r in recs}),
                  "queries_per_gesture": per_gesture, "seed": seed, "examples": examples,
                  "cross_validation": "nested leave-one-person-out: per held-out person, each method's "
                                      "settings are chosen on the others' queries and database only, "
                                      "then scored on the held-out person's queries",
                  "methods": {}}
        for m in methods:
            try:
                result["methods"][m] = nested_person_cv(recs, m, protocol, per_gesture, seed, cfg,
                                                        progress=Progress(f"cv {m}"), feature_cache=cache,
                                                        examples=examples)
            except ValueError as exc:
                raise RmdbError(f"--cross-validate: {exc}") from None
    else:
        result = evaluate(recs, methods, per_gesture, seed, cfg, progress_factory=Progress, protocol=protocol,
                          examples=examples)
        # not cross-validated: the defaults were chosen (issue 5) on the shared persons themselves
        result["tuned_on"] = "RetrievalConfig defaults (issue 5: msrc12 p01 p03 p04 p05 p08) and any flags given"
        result["scored_on"] = result["query_persons"]
    result["load_s"] = load_s
    result["skipped"] = [{"file": f, "reason": r} for f, r in skipped]
    result["data"] = str(directory)
    return result


def check_queries(recs, per_gesture: int, seed: int, protocol: str, examples: int, directory) -> None:
    """RmdbError naming the flag when the evaluation would make no query (a mAP of nothing
    reads as 0.000): too many --examples for the persons, or no true instance to find."""
    from ..motion.classify.evaluation import max_examples, plan_queries

    if plan_queries(recs, per_gesture, seed, protocol, examples=examples):
        return
    n_persons = len({r.person for r in recs})
    if examples > 1:
        raise RmdbError(f"--examples: {examples} leaves no query to evaluate: with {n_persons} persons under "
                        f"--protocol {protocol} each query's clips need more persons of its gesture; "
                        f"at most {max_examples(recs, protocol)} here")
    raise RmdbError(f"{directory}: no recording has a true instance to find under --protocol {protocol} "
                    f"({len(recs)} recordings of {n_persons} persons; see --persons)")


def query_index(index: str, query: str, top: int) -> dict:
    """One query against a persistent index (`rmdb db index`): the arrays memory-mapped, the
    query's own capture the only thing whose features are computed."""
    from ..motion.classify.captures import parse_capture_span
    from ..motion.mocap.load import LoadOptions, load_capture
    from ..motiondb.index import open_index

    t0 = time.perf_counter()
    pi = open_index(index)
    open_ms = 1e3 * (time.perf_counter() - t0)
    fmt, qpath, a_s, b_s = parse_capture_span(query)
    qseq = load_capture(qpath, fmt, LoadOptions())
    if pi.method in ("matchweb-p", "bof-p") and {r["skeleton"] for r in pi.recordings} != {qseq.skeleton}:
        raise RmdbError(f"the index's method {pi.method} compares marker positions and needs one skeleton; "
                        f"query {qseq.skeleton}")
    a = 0 if a_s is None else int(round(a_s * qseq.rate_hz))
    b = qseq.n_frames if b_s is None else min(qseq.n_frames, int(round(b_s * qseq.rate_hz)))
    if b - a < 2:
        raise RmdbError(f"--query {query}: the span holds fewer than two frames")
    t1 = time.perf_counter()
    qfeat = pi.index.query_features(qseq, a, b)
    t2 = time.perf_counter()
    spans = pi.query(qfeat, top=top)
    t3 = time.perf_counter()
    rows = []
    for s in spans:
        rec = pi.recordings[s.recording]
        row = {"file": rec["file"], "start_s": s.start / pi.rate_hz, "end_s": s.stop / pi.rate_hz, "score": s.score}
        if rec.get("gesture"):
            row["gesture"] = rec["gesture"]
            row["contains_action_point"] = any(s.start <= t < s.stop for t in rec["tags"])
        rows.append(row)
    return {"method": pi.method, "index": str(index), "query": {"file": str(qpath), "skeleton": qseq.skeleton,
                                                                  "start_s": a / qseq.rate_hz, "end_s": b / qseq.rate_hz},
            "recordings": len(pi.recordings), "frames": pi.index.n_frames_, "open_ms": open_ms,
            "query_features_ms": 1e3 * (t2 - t1), "query_ms": 1e3 * (t3 - t2), "spans": rows,
            "config": pi.manifest["config"]}


def index_captures(data: list[str] | None, out: str, method: str, jobs: int | None, add: str | None,
                   model_from: str | None, assignment: str | None, soft_width: float) -> dict:
    from ..motion.classify.retrieval import RetrievalConfig
    from ..motiondb.index import add_to_index, build_index

    if jobs is not None and jobs < 1:
        raise RmdbError(f"--jobs: {jobs} must be at least 1")
    if add:
        if data:
            raise RmdbError("--add FILE adds to an existing index: give it without --data")
        return add_to_index(out, add, jobs)
    if not data:
        raise RmdbError("--data FORMAT:DIR (one or more) is needed to build an index")
    cfg = RetrievalConfig()
    if assignment is not None:
        cfg = cfg.with_assignment(assignment, soft_width)
    return build_index(data, out, method, cfg, jobs=jobs, model_from=model_from)


def query_spans(data: str, query: str, top: int, method: str, refine: bool = True, expand: int = 0) -> dict:
    from dataclasses import replace

    from ..motion.classify.captures import load_captures, parse_capture_span
    from ..motion.classify.retrieval import MotionIndex, RetrievalConfig
    from ..motion.mocap.load import LoadOptions, load_capture
    from ..progress import Progress

    opts = LoadOptions()
    seqs, labels, tags, skipped = load_captures(data, opts)
    if not seqs:
        raise RmdbError(f"--data {data}: no readable capture")
    if method in ("matchweb-p", "bof-p"):
        skeletons = {s.skeleton for s in seqs}
        fmt, qpath, a_s, b_s = parse_capture_span(query)
        qseq = load_capture(qpath, fmt, opts)
        if {qseq.skeleton} != skeletons:
            raise RmdbError(f"method {method} compares marker positions and needs one skeleton; "
                            f"data has {sorted(skeletons)}, query {qseq.skeleton} (use bomf or matchweb-f)")
    if expand < 0:
        raise RmdbError(f"--expand: {expand} is out of range")
    idx = MotionIndex(method, replace(RetrievalConfig(), refine=refine, expand=expand))
    t0 = time.perf_counter()
    idx.build(seqs, Progress(f"build {method}"))
    build_s = time.perf_counter() - t0
    fmt, qpath, a_s, b_s = parse_capture_span(query)
    qseq = load_capture(qpath, fmt, opts)
    a = 0 if a_s is None else int(round(a_s * qseq.rate_hz))
    b = qseq.n_frames if b_s is None else min(qseq.n_frames, int(round(b_s * qseq.rate_hz)))
    if b - a < 2:
        raise RmdbError(f"--query {query}: the span holds fewer than two frames")
    t1 = time.perf_counter()
    qfeat = idx.query_features(qseq, a, b)
    spans = idx.query(qfeat, top=top)
    query_ms = 1e3 * (time.perf_counter() - t1)
    rate = seqs[0].rate_hz
    rows = []
    for s in spans:
        row = {"file": seqs[s.recording].source, "start_s": s.start / rate, "end_s": s.stop / rate,
               "score": s.score}
        if labels[s.recording] is not None:
            row["gesture"] = labels[s.recording]
            row["contains_action_point"] = any(s.start <= t < s.stop for t in tags[s.recording])
        rows.append(row)
    return {"method": method, "query": {"file": str(qpath), "skeleton": qseq.skeleton,
                                        "start_s": a / qseq.rate_hz, "end_s": b / qseq.rate_hz},
            "data": data, "recordings": len(seqs), "frames": idx.n_frames_, "build_s": build_s,
            "query_ms": query_ms, "spans": rows, "skipped": [{"file": f, "reason": r} for f, r in skipped]}


def fit_codebook(data: str, out: str, method: str = "bomf") -> dict:
    from dataclasses import replace

    from ..motion.classify.captures import load_captures
    from ..motion.classify.retrieval import MotionIndex, RetrievalConfig
    from ..motion.mocap.load import LoadOptions
    from ..progress import Progress

    if method not in ("bomf", "bof-p"):
        raise RmdbError("--method: codebooks exist for bomf and bof-p")
    seqs, *_ = load_captures(data, LoadOptions())
    idx = MotionIndex(method, replace(RetrievalConfig(), refine=False)).build(seqs, Progress("fit"))
    idx.bag_.save(out)
    return {"out": out, "method": method, "frames": idx.n_frames_,
            "factors": [{"name": f.name, "k": f.k} for f in idx.bag_.factors]}


# ---- commands ----------------------------------------------------------------------------------
def _print_skipped(result: dict) -> None:
    for item in result.get("skipped", []):
        print(f"skipped {item['file']}: {item['reason']}", file=sys.stderr)


def cmd_evaluate(args) -> int:
    result = evaluate_retrieval(args.data, args.persons, args.method, args.queries_per_gesture,
                                args.seed, refine=not args.no_refine, k_m=args.k_m, k_a=args.k_a,
                                levels=args.levels, expand=args.expand, protocol=args.protocol,
                                assignment=args.assignment, soft_width=args.soft_width,
                                cross_validate=args.cross_validate, examples=args.examples)
    for m, v in result["methods"].items():
        if "folds" in v:
            chosen = ", ".join(f"{f['scored_on'][0]}: {f['chosen']}" for f in v["folds"])
            print(f"{m:11s} held-out mAP {v['mean_average_precision']:.3f}  recall@0FP "
                  f"{v['mean_recall_at_0fp']:.3f} (min {v['min_recall_at_0fp']:.3f})  chosen {chosen}",
                  file=sys.stderr)
            continue
        print(f"{m:11s} mAP {v['mean_average_precision']:.3f}  recall@0FP {v['mean_recall_at_0fp']:.3f} "
              f"(min {v['min_recall_at_0fp']:.3f})  in top {v['top_n']} {v['mean_found_in_top']:.3f}  "
              f"build {v['build_s']:.1f} s "
              f"({v['build_frames_per_s']:.0f} frames/s)  query p50 {v['query_ms']['p50']:.1f} ms",
              file=sys.stderr)
    _print_skipped(result)
    emit_json(result, args.json or "-")
    return 0


def cmd_index(args) -> int:
    result = index_captures(args.data, args.out, args.method, args.jobs, args.add, args.model_from,
                            args.assignment, args.soft_width)
    _print_skipped({"skipped": [{"file": x["file"], "reason": x["reason"]} for x in result.get("skipped", [])]})
    emit_json(result, args.json or "-")
    return 0


def cmd_query(args) -> int:
    if args.index:
        if args.data:
            raise RmdbError("--index answers from the index: give it without --data")
        result = query_index(args.index, args.query, args.top)
        emit_json(result, args.json or "-")
        return 0
    if not args.data:
        raise RmdbError("--data FORMAT:DIR or --index INDEX is needed")
    result = query_spans(args.data, args.query, args.top, args.method, refine=not args.no_refine,
                         expand=args.expand)
    _print_skipped(result)
    emit_json(result, args.json or "-")
    return 0


def cmd_codebook(args) -> int:
    result = fit_codebook(args.data, args.out, args.method)
    _print_skipped(result)
    emit_json(result, args.json or "-")
    return 0


def cmd_info(args) -> int:
    from ..motiondb import store
    from ..robot import load_description

    result = store.info(args.directory, load_description(load_config(args).robot_description))
    for name, why in result["rejected"].items():
        print(f"rejected {name}: {why}", file=sys.stderr)
    if args.json:
        emit_json(result, args.json)
        return 0
    for name, g in result["gestures"].items():
        ranges = ", ".join(f"{k} [{a:.2f}, {b:.2f}]" for k, (a, b) in g["parameters"].items())
        found = ""
        if g["origin"] == "captures":
            found = (f"  captured {g.get('examples_captured', g['examples'])}"
                     + (f" + {g['filled_blends']} corrected blends (area {g['coverage_captured_share']:.0%} "
                        f"captured)" if g.get("filled_blends") is not None else "")
                     + (f", right label {g['found_spans_with_the_right_label']}"
                        if "found_spans_with_the_right_label" in g else ""))
        print(f"{name:<16} {g['examples']:3d} examples, {g['frames']:4d} frames, key {g['key_frame']:3d}"
              f"  {g['origin']:<9} {ranges}{found}")
    return 0


def cmd_build(args) -> int:
    from ..motiondb import build
    from ..motiondb.build_spec import load_build_spec
    from ..motiondb.library import GestureLibrary
    from ..robot import load_description

    cfg = load_config(args)
    robot = load_description(cfg.robot_description)
    lib = GestureLibrary(robot, cfg.gestures_directory, cfg.executor.rate_hz)
    spec = load_build_spec(args.build_spec, args.data, cfg.gestures_directory)
    index = None
    if args.index:
        from ..motiondb.index import open_index

        index = open_index(args.index)
    result = build.build(args.out, spec, robot, lib, progress=lambda m: print(m, file=sys.stderr), index=index,
                         jobs=args.jobs)
    emit_json(result, args.json or "-")
    return 0


def cmd_add_gesture(args) -> int:
    """`rmdb db add-gesture NAME --reference FORMAT:FILE@START-END`: the gesture's declaration
    file written (`motiondb/declare.py`), then its examples found and built into the database."""
    from ..atomic import atomic_write_text
    from ..motiondb import build
    from ..motiondb.build_spec import load_build_spec
    from ..motiondb.declare import write_captured_gesture
    from ..motiondb.library import GestureLibrary
    from ..robot import load_description

    cfg = load_config(args)
    robot = load_description(cfg.robot_description)
    gestures = Path(args.gestures or cfg.gestures_directory)
    target = gestures / f"{args.name.upper()}.yaml"
    previous = target.read_text() if target.is_file() else None     # what --force replaces
    path = write_captured_gesture(gestures, args.name, args.reference, args.examples, args.data,
                                  labels=args.label or (), force=args.force)
    print(f"wrote {path}", file=sys.stderr)
    result = {"declaration": str(path)}
    if not args.no_build:
        try:
            lib = GestureLibrary(robot, gestures, cfg.executor.rate_hz)
            spec = load_build_spec(args.build_spec, args.data, gestures)
            result.update(build.build(args.db, spec, robot, lib, progress=lambda m: print(m, file=sys.stderr),
                                      only={args.name.upper()}))
        except BaseException:
            # nothing half-added: a daemon must not load a declaration whose build failed
            if previous is None:
                path.unlink(missing_ok=True)
            else:
                atomic_write_text(path, previous)
            print(f"build failed: {'removed' if previous is None else 'restored'} {path}", file=sys.stderr)
            raise
    emit_json(result, args.json or "-")
    return 0


def cmd_retarget(args) -> int:
    import numpy as np

    from ..atomic import atomic_open
    from ..experiments.plots import robot_gif
    from ..motion.mocap.load import LoadOptions, load_capture, parse_source
    from ..motion.mocap.skeleton_map import load_skeleton_map
    from ..motion.retarget import retarget
    from ..robot import load_description

    cfg = load_config(args)
    robot = load_description(cfg.robot_description)
    fmt, path = parse_source(args.capture)
    seq = load_capture(path, "kinect" if fmt == "msrc12" else fmt, LoadOptions(skeleton=args.skeleton))
    mapping = load_skeleton_map(args.skeleton or seq.skeleton)
    if not mapping.retarget:
        raise RmdbError(f"{mapping.path}: the skeleton mapping has no 'retarget' section")
    out = retarget(seq, robot, mapping.retarget)
    result = {"capture": str(path), "skeleton": mapping.name, "frames": int(len(out.q)),
              "rate_hz": out.rate_hz, "mean_error_m": out.mean_error_m,
              "max_error_m": float(np.nanmax(out.error_m))}
    if args.out:
        with atomic_open(args.out, "wb") as fh:
            np.savez(fh, q=out.q, error_m=out.error_m, rate_hz=np.array(out.rate_hz),
                     channels=np.array(robot.channel_names))
        result["out"] = args.out
    if args.gif:
        robot_gif(Path(args.gif), robot, np.arange(len(out.q)) / out.rate_hz, out.q)
        result["gif"] = args.gif
    emit_json(result, args.json or "-")
    return 0


# ---- parsers -----------------------------------------------------------------------------------
def register(sub, common, common_without_config) -> None:
    db = sub.add_parser("db", help="motion database: classification, retrieval, evaluation", parents=[common])
    dbsub = db.add_subparsers(dest="db_cmd", required=True)

    de = dbsub.add_parser("evaluate", help="leave-one-person-out retrieval on MSRC-12 (Table 4.1)",
                          parents=[common])
    de.add_argument("--data", required=True, help="msrc12:DIR")
    de.add_argument("--persons", help="e.g. p01,p03-p05 (default: all)")
    de.add_argument("--method", help="bomf, matchweb-p, matchweb-f, bof-p, comma-separated (default: all)")
    de.add_argument("--queries-per-gesture", type=int, default=10)
    de.add_argument("--protocol", choices=("leave-one-person-out", "within-person", "thesis"),
                    default="leave-one-person-out",
                    help="search other persons' recordings (the default), the query person's own, or "
                         "(thesis 4.1.3) everyone's with only the query span left out")
    de.add_argument("--assignment", choices=("hard", "soft"),
                    help="codebook assignment for every histogram method (bomf and bof-p alike); "
                         "default: bomf soft, bof-p hard")
    de.add_argument("--soft-width", type=float, default=5.0,
                    help="soft assignment's kernel width, in median nearest-centre distances")
    de.add_argument("--cross-validate", action="store_true",
                    help="choose each method's settings by nested leave-one-person-out and report "
                         "only held-out persons' scores (with the tuned-on / scored-on persons per fold)")
    de.add_argument("--seed", type=int, default=0)
    de.add_argument("--no-refine", action="store_true", help="skip bomf's DP refinement")
    de.add_argument("--k-m", type=int, help="clusters per movement factor (default 4, thesis 4.1.1)")
    de.add_argument("--k-a", type=int, help="clusters per appearance factor (default 6)")
    de.add_argument("--levels", type=int, help="temporal pyramid levels L (default 2)")
    de.add_argument("--expand", type=int, help="bomf: re-rank with the K best spans as extra queries (default 0)")
    de.add_argument("--examples", type=int, default=1,
                    help="clips per query: the query's own and one by each of N-1 other "
                         "persons, their scores fused (default 1, the thesis)")
    add_json_option(de)
    de.set_defaults(func=cmd_evaluate)

    dq = dbsub.add_parser("query", help="ranked similar spans for one query span", parents=[common])
    dq.add_argument("--data", help="FORMAT:DIR or FORMAT:FILE (bvh, c3d, kinect, msrc12), indexed for this query")
    dq.add_argument("--index", help="a persistent index (`rmdb db index`), memory-mapped; instead of --data")
    dq.add_argument("--query", required=True, help="FORMAT:FILE[@start_s-end_s]")
    dq.add_argument("--top", type=int, default=10)
    dq.add_argument("--method", default="bomf", choices=list(QUERY_METHODS))
    dq.add_argument("--no-refine", action="store_true")
    dq.add_argument("--expand", type=int, default=0, help="bomf: re-rank with the K best spans as extra queries")
    add_json_option(dq)
    dq.set_defaults(func=cmd_query)

    dx = dbsub.add_parser("index", help="a persistent index: features, codebooks, window histograms as .npy",
                          parents=[common])
    dx.add_argument("--data", action="append", help="FORMAT:DIR or FORMAT:FILE; repeat for several")
    dx.add_argument("--out", required=True, help="the index directory (built, or added to with --add)")
    dx.add_argument("--add", metavar="FILE", help="index FORMAT:FILE (or DIR) with the stored model and append it")
    dx.add_argument("--method", default="bomf", choices=list(QUERY_METHODS))
    dx.add_argument("--jobs", type=int, help="worker processes for loading and features (default: all cores)")
    dx.add_argument("--model-from", help="take the normalisation and codebooks from this index instead of fitting")
    dx.add_argument("--assignment", choices=("hard", "soft"), help="codebook assignment (default: the method's)")
    dx.add_argument("--soft-width", type=float, default=5.0)
    add_json_option(dx)
    dx.set_defaults(func=cmd_index)

    # `db build --config` is the build specification, so the runtime config goes before `db`
    dbb = dbsub.add_parser("build", help="the motion database from captures and authored keyframes",
                           parents=[common_without_config])
    dbb.add_argument("--out", required=True)
    dbb.add_argument("--data", default=str(SHARED_DATA),
                     help="the root the build specification's capture paths are relative to "
                          "(default: ../shared/data)")
    dbb.add_argument("--config", dest="build_spec", default=str(BUILD_SPEC),
                     help="build specification: captures, captured gestures, references "
                          "(default: database/build.yaml)")
    dbb.add_argument("--index", help="a bomf index (`rmdb db index`) of exactly the build's captures, "
                                     "searched instead of indexing them again")
    add_json_option(dbb)
    dbb.add_argument("--jobs", type=int, default=None,
                     help="worker processes reading the captures and retargeting the gestures (default: every core)")
    dbb.set_defaults(func=cmd_build)

    dba = dbsub.add_parser("add-gesture", help="a new gesture from a reference clip: its declaration file "
                           "written, its examples found in the captures and built into the database",
                           parents=[common_without_config])
    dba.add_argument("name", help="the gesture's name, e.g. BECKON")
    dba.add_argument("--reference", required=True, action="append",
                     help="FORMAT:FILE[@start_s-end_s] (repeat for a few reference clips)")
    dba.add_argument("--examples", type=int, default=12, help="examples to find (default 12)")
    dba.add_argument("--label", action="append", help="a capture label that counts a found span as right "
                     "(Bandai file-name content, MSRC-12 G#); only reported")
    dba.add_argument("--data", default=str(SHARED_DATA), help="the captures' root (default: ../shared/data)")
    dba.add_argument("--config", dest="build_spec", default=str(BUILD_SPEC),
                     help="build specification naming the captures to search (default: database/build.yaml)")
    dba.add_argument("--gestures", help="gesture directory to write to (default: the configuration's)")
    dba.add_argument("--db", default="database/motion", help="motion database to add it to")
    dba.add_argument("--no-build", action="store_true", help="only write the declaration file")
    dba.add_argument("--force", action="store_true", help="replace an existing declaration of that name")
    add_json_option(dba)
    dba.set_defaults(func=cmd_add_gesture)

    dbi = dbsub.add_parser("info", help="gestures, example counts, parameter ranges, sources", parents=[common])
    dbi.add_argument("directory", nargs="?", default="database/motion")
    add_json_option(dbi)
    dbi.set_defaults(func=cmd_info)

    dr = dbsub.add_parser("retarget", help="a capture onto the robot's joints (IK, arm length normalised)",
                          parents=[common])
    dr.add_argument("capture", help="FORMAT:FILE or a .bvh/.csv/.c3d path")
    dr.add_argument("--skeleton", help="skeleton mapping name or file (default: guessed)")
    dr.add_argument("--out", help="joint trajectory as npz (q, error_m, rate_hz, channels)")
    dr.add_argument("--gif", help="the robot model performing it")
    add_json_option(dr)
    dr.set_defaults(func=cmd_retarget)

    dc = dbsub.add_parser("codebook", help="fit and save the k-means codebooks (npz)", parents=[common])
    dc.add_argument("--data", required=True, help="FORMAT:DIR")
    dc.add_argument("--method", default="bomf", choices=["bomf", "bof-p"])
    dc.add_argument("--out", required=True)
    add_json_option(dc)
    dc.set_defaults(func=cmd_codebook)
