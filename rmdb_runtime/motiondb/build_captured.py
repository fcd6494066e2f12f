"""Captured gestures of `rmdb db build` (thesis 3.3-3.4, 4.1.4): examples found in every
capture by the classifier, retargeted, checked, aligned and parameterised.

Per gesture (`build_spec.CapturedGesture`): each of its one or few reference clips is searched
for in all captures at once, Bandai BVH and MSRC-12 Kinect alike (the skeleton-independent
Bag-of-motion-features search with DP refinement, `classify/retrieval.py`); the ranked lists
are merged rank by rank (the best span of every reference, then the second best, ...; a span
overlapping one already taken is the same motion). Spans are then taken in that order until the
gesture has its examples, each retargeted onto the robot (`retarget.py`) and rejected when

  retargeting error   the robot follows the pose worse than `retarget_max_error_m`
  velocity            even played up to `max_stretch` times slower (build.yaml), the fastest motion the
                      valves can make strays from it by more than VELOCITY_MAX_DEVIATION_RAD
                      over most of its frames
  self-collision      it still self-collides after the hands are lifted off the lap

Labels (Bandai's file names, MSRC-12's tagstreams: the recording's gesture and a span holding
one of its action points) are never used to find or choose a span, only to report how many of
the found spans are right. One-hand gestures are stored left-handed: an example made with the
right hand is mirrored (`mirror.py`) and only the torso, neck and left arm are kept (a gesture
file declaring `one_hand`, or driving the left arm only, like BYEBYE). Examples
are DTW-aligned to the first reference, the key pose is the start of the mean's stroke, and
each example's parameter is measured at it by FK as the gesture file declares (the hand's
position for POINT and PUNCH, where the face looks). With `fill`, the points of the hand grid
over thesis 4.2.1's target area no captured hand comes within COVER_RADIUS_M of get an example
too: the eq. 3.10 blend of the captured examples there, its key pose corrected onto the point
(`key_pose.py`) -- a blend of real motion, never an authored one; the share of the area the
captured hands cover is reported.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RmdbError
from ..motion.dtw import warp_to
from .entry_check import KEY_FRAME_MAX_SHARE
from .measure import colliding_examples, hand_grid, measured_parameters
from .store import GestureEntry

STROKE_SHARE = 0.9       # the key pose: the first peak this close to the furthest pose
CANDIDATES_PER_EXAMPLE = 3   # ranked spans asked of each reference per wanted example
COVER_RADIUS_M = 0.1     # a target within this of a captured hand is covered (thesis 4.2.1's 100 mm)
COVERAGE_SAMPLES = (6, 6, 3)   # points per axis over the hand grid's box for the covered share
FILL_IK_ITERATIONS = 40
_BANDAI_LABEL = re.compile(r"dataset-\d+_([a-z-]+)_")


def stroke_start_frame(frames: np.ndarray) -> int:
    """The key pose of a captured gesture: the start of its stroke, the first peak of the
    distance from the start pose that comes within STROKE_SHARE of the furthest pose in the
    first KEY_FRAME_MAX_SHARE of the frames (the bow's depth; the wave's hands first up).
    Not the furthest pose overall: a wave that ends with its hands lowered is furthest from
    its start at its last frame, and a transition to that key pose skips the whole wave
    (thesis 3.5.4: the transition goes to the next motion's first key pose)."""
    d = np.linalg.norm(frames - frames[0], axis=1)
    head = d[:int(KEY_FRAME_MAX_SHARE * (len(d) - 1)) + 1]
    k = int(np.flatnonzero(head >= STROKE_SHARE * head.max())[0])
    while k + 1 < len(head) and head[k + 1] >= head[k]:
        k += 1
    return k


@dataclass
class Captures:
    """Every capture of the build, with what is known about it (only for reporting)."""
    sequences: list = field(default_factory=list)
    labels: list[str] = field(default_factory=list)       # Bandai content or MSRC-12 "G3"
    tags: list[np.ndarray | None] = field(default_factory=list)   # MSRC-12 action points (frames)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    hashes: dict[str, str] = field(default_factory=dict)  # file -> sha256

    def add(self, seq, label: str, tags=None) -> None:
        self.sequences.append(seq)
        self.labels.append(label)
        self.tags.append(tags)


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def capture_jobs(spec) -> list[tuple]:
    """The spec's capture files in build order, each (format, file, MSRC-12 tagstream or None,
    skeleton), and the capture directories that do not exist."""
    jobs, missing = [], []
    for fmt, directory, skeleton in spec.captures:
        if not directory.is_dir():
            missing.append((str(directory), "no such directory"))
            continue
        if fmt == "msrc12":
            tagfiles = {p.stem.lower(): p for p in directory.glob("*") if p.suffix.lower() == ".tagstream"}
            jobs += [(fmt, f, tagfiles.get(f.stem.lower()), skeleton) for f in sorted(directory.glob("*.csv"))]
        else:
            ext = {"bvh": "*.bvh", "c3d": "*.c3d", "kinect": "*.csv"}[fmt]
            jobs += [(fmt, f, None, skeleton) for f in sorted(directory.glob(ext))]
    return jobs, missing


def load_capture_file(job: tuple, features: bool):
    """One capture file of `capture_jobs` -> (sequence, label, action points, (features, valid)
    of the retrieval or None), or (file, reason) when it cannot be read. Runs in a worker."""
    from ..errors import MocapError
    from ..motion.classify.evaluation import load_msrc12_file
    from ..motion.classify.retrieval import MotionIndex, RetrievalConfig
    from ..motion.mocap.load import LoadOptions, load_capture

    fmt, path, tag_path, skeleton = job
    opts = LoadOptions(skeleton=skeleton)
    try:
        if fmt == "msrc12":
            rec = load_msrc12_file(path, tag_path, opts)
            seq, label, tags = rec.seq, rec.gesture, rec.tags
        else:
            seq = load_capture(path, fmt, opts)
            m = _BANDAI_LABEL.search(Path(seq.source).name)
            label, tags = (m.group(1) if m else ""), None
    except MocapError as exc:
        return str(path), str(exc)
    feat = MotionIndex("bomf", RetrievalConfig()).features(seq) if features else None
    return seq, label, tags, feat


def _call(fn_args):
    fn, args = fn_args
    return fn(*args)


def parallel_map(fn, items: list, jobs: int) -> list:
    """fn over items in order, spread over `jobs` forked worker processes; in this process
    with jobs <= 1. Forked, not spawned (joblib's loky): a fresh interpreter re-imports numpy,
    scipy and numba and loads every compiled kernel from numba's cache again, which cost the
    build 17 s of CPU over two workers; a forked worker starts with what this process loaded.
    The workers run no parallel (OpenMP) kernel, so forking after the index's is safe."""
    if jobs <= 1 or len(items) <= 1:
        return [fn(*it) for it in items]
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(min(jobs, len(items))) as pool:
        return pool.map(_call, [(fn, it) for it in items], chunksize=max(1, len(items) // (4 * jobs)))


def load_captures(spec, features: bool = False, jobs: int = 1) -> tuple[Captures, list | None]:
    """The spec's capture directories: BVH (labels from Bandai file names) and MSRC-12 (labels
    and action points from the tagstreams), read over `jobs` processes; a file that cannot be
    read is skipped and listed. With `features`, also each capture's retrieval features."""
    out = Captures()
    files, out.skipped = capture_jobs(spec)
    feats = []
    for r in parallel_map(load_capture_file, [(job, features) for job in files], jobs):
        if len(r) == 2:
            out.skipped.append(r)
            continue
        out.add(*r[:3])
        feats.append(r[3])
    return out, (feats if features else None)


def _slice(seq, clip):
    """The clip's span of a loaded capture (the whole capture without a span)."""
    if clip.start_s is None:
        return seq, 0, seq.n_frames
    a = max(0, int(round(clip.start_s * seq.rate_hz)))
    b = min(seq.n_frames, int(round(clip.end_s * seq.rate_hz)))
    if b - a < 2:
        raise RmdbError(f"{clip.path}: span {clip.start_s}-{clip.end_s} s holds fewer than two frames")
    return seq.with_positions(seq.positions_m[a:b]), a, b


def merged_spans(ranked: list[list], max_overlap: float) -> list:
    """Ranked span lists, one per reference -> one list, rank by rank; a span overlapping an
    earlier one of the same recording by `max_overlap` of the shorter is dropped."""
    out, taken = [], {}
    for rank in range(max((len(r) for r in ranked), default=0)):
        for spans in ranked:
            if rank >= len(spans):
                continue
            s = spans[rank]
            same = taken.setdefault(s.recording, [])
            if any(min(s.stop, b) - max(s.start, a) >= max_overlap * min(s.stop - s.start, b - a)
                   for a, b in same):
                continue
            same.append((s.start, s.stop))
            out.append(s)
    return out


def right_label(captures: Captures, k: int, start: int, stop: int, labels: tuple[str, ...]) -> bool:
    """Whether span [start, stop) of capture k carries one of `labels` (MSRC-12: the
    recording's gesture, and one of its action points inside the span)."""
    if captures.labels[k] not in labels:
        return False
    tags = captures.tags[k]
    return tags is None or bool(np.any((tags >= start) & (tags < stop)))


ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow")


VELOCITY_MAX_DEVIATION_RAD = 0.3    # the valves' fastest version strays at most this far ...
VELOCITY_FOLLOWED_SHARE = 0.5        # ... over at least this share of the frames


class Retargeter:
    """Captures onto the robot: (pose-fit error m, how far (rad) the fastest motion the valves
    can make strays from the capture even played up to `max_stretch` times slower -- over the
    VELOCITY_FOLLOWED_SHARE of its frames it follows best --, playable frames (T, 42) with the
    hands lifted off the lap, the time stretch used). The thesis plays captured motion on a
    slower pneumatic robot: a wave too fast for the valves is played slower, not dropped. Not the peak speed: Kinect jitter and the IK's flips near a
    raised arm are fast but brief, and the played, rate-limited motion smooths them over; a
    wave twice too fast for the valves strays all along."""

    def __init__(self, robot, checker, max_stretch: float):
        self.robot, self.checker, self.max_stretch, self._maps = robot, checker, max_stretch, {}

    def __call__(self, seq):
        from ..motion.clearance import lift_clear
        from ..motion.mocap.skeleton_map import load_skeleton_map
        from ..motion.retarget import VELOCITY_SHARE, limit_velocity, playable, retarget

        robot = self.robot
        if seq.skeleton not in self._maps:
            self._maps[seq.skeleton] = load_skeleton_map(seq.skeleton).retarget
        out = retarget(seq, robot, self._maps[seq.skeleton])
        vmax = VELOCITY_SHARE * robot.velocity_limit
        q, stretch = playable(robot, out.q_fit, out.rate_hz, self.max_stretch)
        t_new = np.linspace(0, len(out.q_fit) - 1, len(q))          # the stretched capture itself
        wanted = np.stack([np.interp(t_new, np.arange(len(out.q_fit)), out.q_fit[:, c])
                           for c in range(out.q_fit.shape[1])], axis=1)
        per_frame = np.abs(q - wanted).max(axis=1)
        stray = float(np.quantile(per_frame, VELOCITY_FOLLOWED_SHARE)) if len(q) else 0.0
        if self.checker is not None:      # a standing subject's arms through the seated robot's lap
            q, _clear = lift_clear(robot, self.checker, q)
            q = limit_velocity(q, vmax, out.rate_hz)
        return out.mean_error_m, stray, q, stretch


def one_armed(kg) -> bool:
    """Whether gesture file kg is made with one hand: declared `one_hand` (POINT, PUNCH), or its
    keyframes drive only the left arm (BYEBYE): stored left-handed either way."""
    sided = [c for c in kg.channels if c.endswith(("_l", "_r")) and not c.startswith("eye_")]
    return kg.one_hand or (bool(sided) and all(c.endswith("_l") for c in sided))


def left_handed(robot, joints: list[str], q: np.ndarray) -> tuple[np.ndarray, bool]:
    """Frames (T, J) over `joints` -> the same motion made with the left hand, and whether it was
    mirrored (the right arm moved more than the left)."""
    from ..motion.mirror import mirror

    def travel(side):
        cols = [joints.index(f"{j}_{side}") for j in ARM]
        return float(np.ptp(q[:, cols], axis=0).sum())

    if travel("l") >= travel("r"):
        return q, False
    ch = robot.indices(joints)
    out_ch, frames = mirror(robot, ch, q)
    pos = {int(c): k for k, c in enumerate(out_ch)}
    return frames[:, [pos[int(c)] for c in ch]], True


def capture_search(spec, index=None, jobs: int = 1):
    """(Captures, the Bag-of-motion-features index over all of them) for spec.captures, the
    files read and their features extracted over `jobs` processes. `index`: a persistent
    index (motiondb/index.py) of exactly these captures, searched instead of building one."""
    from ..motion.classify.retrieval import MotionIndex, RetrievalConfig

    caps, feats = load_captures(spec, features=index is None, jobs=jobs)
    if not caps.sequences:
        raise RmdbError(f"{spec.path}: captures: nothing to build from "
                        f"({', '.join(str(d) for _f, d, _s in spec.captures)})")
    if index is not None:
        from .index import check_index_covers

        return caps, check_index_covers(index, [s.source for s in caps.sequences]).index
    return caps, MotionIndex("bomf", RetrievalConfig()).build(caps.sequences, features=feats)


@dataclass
class GestureTask:
    """What one captured gesture's examples are made from, found in the parent process: the
    first reference's clip, the labelled clips and the ranked candidate spans (sliced
    sequences), so the retargeting and checks can run in a worker (`gesture_examples`)."""
    name: str
    g: object                     # build_spec.CapturedGesture
    kg: object | None             # its gesture file (keyframes.KeyframeGesture), when known
    max_error_m: float
    max_stretch: float
    references: list[str]         # "file@span" of every reference
    reference: object             # the first reference's clip (MarkerSequence)
    rate_hz: float
    labelled: list[tuple]         # (clip sequence, "file@span (labelled)")
    candidates: list[tuple]       # (span sequence, "file@span", file name, carries the right label)
    attribution: str | None


def build_captured(robot, spec, library=None, progress=print, checker=None, only=None, search=None,
                   jobs: int = 1):
    """Examples of spec.captured (or the names in `only`) from spec.captures: (entries,
    provenance per gesture, the captures' file hashes, skipped captures, rejected spans).
    `search`: a `capture_search(spec)` made before (tests share one). The search runs here;
    each gesture's retargeting and checks over `jobs` worker processes."""
    from ..motion.mocap.load import load_capture

    wanted = {n: g for n, g in spec.captured.items() if only is None or n in only}
    if not wanted:
        return [], {}, {}, [], []
    caps, index = search or capture_search(spec, jobs=jobs)
    cfg = index.cfg
    root = spec.data_root
    paths: dict[str, Path] = {}

    def rel(path) -> str:
        p = Path(path).resolve()
        name = str(p.relative_to(root)) if p.is_relative_to(root) else str(p)
        paths[name] = p
        return name

    tasks = []
    for name, g in wanted.items():
        ref_seqs = []
        for clip in g.references:
            full = load_capture(clip.path, clip.fmt)
            ref_seqs.append((clip, full, *_slice(full, clip)[1:]))
        labelled = [(_slice(load_capture(c.path, c.fmt), c)[0], f"{rel(c.path)}{_span(c)} (labelled)")
                    for c in g.labelled]
        given = {Path(c.path) for c in g.labelled}
        top = CANDIDATES_PER_EXAMPLE * g.examples + len(g.labelled)
        ranked = [index.query(index.query_features(full, a, b), top=top) for _c, full, a, b in ref_seqs]
        candidates = []
        for sp in merged_spans(ranked, cfg.max_overlap):
            seq = caps.sequences[sp.recording]
            if Path(seq.source) in given:
                continue                                      # that file's gesture is given already
            ok = right_label(caps, sp.recording, sp.start, sp.stop, g.labels) if g.labels else False
            file = rel(seq.source)
            candidates.append((seq.with_positions(seq.positions_m[sp.start:sp.stop]),
                               f"{file}@{sp.start / seq.rate_hz:.2f}-{sp.stop / seq.rate_hz:.2f}s", file, ok))
        tasks.append(GestureTask(
            name, g, library.keyframes.get(name) if library is not None else None,
            g.retarget_max_error_m or spec.retarget_max_error_m, g.max_stretch or spec.max_stretch,
            [rel(c.path) + _span(c) for c in g.references], _slice(ref_seqs[0][1], ref_seqs[0][0])[0],
            ref_seqs[0][1].rate_hz, labelled, candidates, spec.attribution))
    entries, prov, rejected, hashes = [], {}, [], {}
    for task, (entry, p, rej, examined) in zip(tasks, parallel_map(
            gesture_examples, [(robot, checker, t) for t in tasks], jobs)):
        if entry is None:
            raise RmdbError(f"{task.g.declared_in}: captured.{task.name}: no span survived retargeting")
        entries.append(entry)
        prov[task.name] = p
        rejected += rej
        for file in [r.split("@")[0] for r in task.references] + [s.split("@")[0] for _q, s in task.labelled] + examined:
            if file not in hashes:
                hashes[file] = file_sha256(paths[file])
        counts = p["rejected"]
        progress(f"{task.name}: {p['examples_captured']} examples from captures"
                 + (f" ({p['found_spans_with_the_right_label']} found spans right)" if task.g.labels else "")
                 + (f", {p.get('filled_blends', 0)} corrected blends fill the target area" if task.g.fill else "")
                 + f"; rejected {counts}")
    return entries, prov, hashes, caps.skipped, rejected


def gesture_examples(robot, checker, task: GestureTask):
    """One captured gesture (a worker's job): the candidate spans taken in order until the
    gesture has its examples, each retargeted and checked; aligned, measured and, with `fill`,
    completed by corrected blends. -> (GestureEntry or None when no span survived, provenance,
    rejected spans, the files of the spans examined)."""
    from ..motion.retarget import CHAINS

    g, kg, name = task.g, task.kg, task.name
    joints = [j for chain, _ in CHAINS for j in chain]
    on_robot = Retargeter(robot, checker, task.max_stretch)
    one_hand = bool(kg and one_armed(kg))
    keep = [j for j in joints if not (one_hand and j.endswith("_r"))]
    cols = [joints.index(j) for j in keep]
    ch_all = robot.indices(joints)
    _e, _n, ref_q, ref_stretch = on_robot(task.reference)
    ref_q = ref_q[:, ch_all]
    if one_hand:
        ref_q, _ = left_handed(robot, joints, ref_q)
    ref_q = ref_q[:, cols]
    examples, sources, counts = [], [], {"retargeting_error": 0, "velocity": 0, "self_collision": 0}
    found = right = kept_right = mirrored = 0
    stretches: list[float] = []
    rejected, examined = [], []

    def take(part, span: str) -> str | None:
        """Retarget one clip; keep it as an example, or say why not."""
        nonlocal mirrored
        err, needed, q, stretch = on_robot(part)
        why = None
        if err > task.max_error_m:
            why = "retargeting_error"
        elif needed > VELOCITY_MAX_DEVIATION_RAD:
            why = "velocity"
        if why is None:
            q = q[:, ch_all]
            if one_hand:
                q, flipped = left_handed(robot, joints, q)
            else:
                flipped = False
            example = warp_to(ref_q, q[:, cols])
            if colliding_examples(robot, checker, robot.indices(keep), example[None])[0]:
                why = "self_collision"
        if why is not None:
            counts[why] += 1
            rejected.append({"gesture": name, "span": span, "error_m": round(err, 4),
                             "reason": why, **({"velocity_stray_rad": round(needed, 3)} if why == "velocity" else {})})
            return why
        mirrored += flipped
        examples.append(example)
        stretches.append(round(stretch, 2))
        sources.append(span + (" (mirrored)" if flipped else "")
                       + (f" (played {stretch:.2f}x slower)" if stretch > 1.0 else ""))
        return None

    for part, span in task.labelled:                          # given clips, taken as they are
        take(part, span)
    for part, span, file, ok in task.candidates:
        if len(examples) >= g.examples + len(task.labelled):
            break
        found += 1
        right += ok
        examined.append(file)
        if take(part, span) is None:
            kept_right += ok
    if not examples:
        return None, {}, rejected, examined
    frames = np.array(examples)
    key = stroke_start_frame(frames.mean(axis=0))
    ch = robot.indices(keep)
    params, pnames = np.zeros((len(frames), 0)), ()
    measured = measured_parameters(robot, kg, robot.full_frames(ch, frames[:, key])) if kg else None
    p = {"source": "captures", "references": task.references,
         "declared_in": Path(g.declared_in).name, "spans_found": found,
         "examples_captured": len(frames), "mirrored_from_the_right_hand": mirrored,
         "rejected": dict(counts), "retarget_max_error_m": task.max_error_m,
         "max_stretch": on_robot.max_stretch, "time_stretch_per_example": stretches,
         "reference_time_stretch": round(ref_stretch, 2), "labelled_clips_used": sum(s.endswith("(labelled)") for s in sources)}
    if g.labels:
        p["labels"] = list(g.labels)
        p["found_spans_with_the_right_label"] = f"{right}/{found}"
        p["right_label_share"] = round(right / found, 3) if found else 0.0
        kept_found = sum(not s.endswith("(labelled)") for s in sources)
        p["examples_with_the_right_label"] = f"{kept_right}/{kept_found}"
    if measured is not None:
        params, pnames = measured, kg.database.parameter_names
        if g.fill and "x" in pnames:
            frames, params, sources, fill_prov = fill_hand_area(robot, checker, kg, ch, frames, key,
                                                                 params, pnames, list(sources))
            p.update(fill_prov)
    if task.attribution:
        p["data"] = task.attribution
    entry = GestureEntry(name, tuple(keep), frames, key, params, tuple(pnames), tuple(sources),
                         task.rate_hz, "captures")
    return entry, p, rejected, examined


def _span(clip) -> str:
    return f"@{clip.start_s:.2f}-{clip.end_s:.2f}s" if clip.start_s is not None else ""


def coverage_share(hands: np.ndarray, radius_m: float = COVER_RADIUS_M) -> float:
    """Share of the hand grid's box (thesis 4.2.1's area at two depths) within radius_m of a hand."""
    g = hand_grid()
    lo, hi = g.min(axis=0), g.max(axis=0)
    axes = [np.linspace(lo[k], hi[k], COVERAGE_SAMPLES[k]) for k in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    d = np.linalg.norm(pts[:, None, :] - hands[None, :, :], axis=2).min(axis=1)
    return float((d <= radius_m).mean())


def fill_hand_area(robot, checker, kg, ch, frames, key, params, pnames, sources):
    """Examples at the hand-grid points no captured hand comes near: the eq. 3.10 blend of the
    captured examples there with its key pose corrected onto the point."""
    from ..motion.key_pose import correct_key_pose
    from ..motion.synthesis import ExampleSet

    xyz = [list(pnames).index(k) for k in ("x", "y", "z")]
    hands = params[:, xyz]
    blend = ExampleSet(kg.name, ch, frames, key, hands, ("x", "y", "z"), hands.min(axis=0),
                       np.maximum(hands.max(axis=0), hands.min(axis=0) + 1e-6))
    grid = hand_grid()
    far = np.linalg.norm(grid[:, None, :] - hands[None, :, :], axis=2).min(axis=1) > COVER_RADIUS_M
    new, new_sources, colliding = [], [], 0
    for point in grid[far]:
        f = correct_key_pose(robot, blend.synthesize(point)[None], ch, key, point[None], iters=FILL_IK_ITERATIONS)
        if colliding_examples(robot, checker, ch, f)[0]:
            colliding += 1
            continue
        new.append(f[0])
        new_sources.append("blend of the captured examples, key pose corrected to hand ("
                           + ", ".join(f"{v:.2f}" for v in point) + ") m")
    prov = {"coverage_captured_share": round(coverage_share(hands), 3),
            "coverage_radius_m": COVER_RADIUS_M,
            "captured_hand_range_m": {k: [round(float(hands[:, j].min()), 3), round(float(hands[:, j].max()), 3)]
                                      for j, k in enumerate("xyz")},
            "filled_blends": len(new), "fill_points_self_colliding": colliding}
    if not new:
        return frames, params, sources, prov
    new = np.array(new)
    measured = measured_parameters(robot, kg, robot.full_frames(ch, new[:, key]))
    return (np.concatenate([frames, new]), np.concatenate([params, measured]),
            sources + new_sources, prov)
