"""`rmdb db build`: the motion database from captures and authored keyframes (thesis 3.4).

Captured gestures (`build_captured.py`, declared in `database/build.yaml` or a gesture file's
`captured:` key): one or a few reference clips per gesture are searched for in every capture
(Bandai BVH and MSRC-12 Kinect together) with Bag-of-motion-features and DP refinement; the
found spans are retargeted, checked (retargeting error, velocity, self-collision), DTW-aligned
and measured. Labels are only counted, never needed.

Authored gestures, the fallback for what no capture holds: the keyframe files under
database/gestures rendered with variations (a grid over the gesture's Table 3.2 parameters,
else amplitude and timing), aligned by DTW; each example's parameter is measured at its key
pose by forward kinematics, as the gesture file's `database` key declares (`keyframes.py`);
`examples: hand_grid` gestures get the hand put on a grid of points.

provenance.yaml says per gesture where it came from (capture files with their SHA-256, the
spans, the rejections), with the code commit and the numpy/scipy/numba versions that built it.
Deterministic: files are taken in sorted order and nothing is random.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ..atomic import output_directory
from ..errors import RmdbError
from .store import GestureEntry, save_entry, write_provenance
from ..motion.dtw import warp_to
from .build_captured import build_captured, capture_search, stroke_start_frame  # noqa: F401 - public here too
from .entry_check import EntryError, check_entry
from .measure import colliding_examples, hand_grid, measured_parameters  # noqa: F401 - public here too

FAR_M = 2.0              # the authored arm aims at a far point along the shoulder->target ray
HAND_IK_ITERATIONS = 40
MIN_EXAMPLES = 10
VARIATION_KNOBS = ("amplitude", "speed")


ATTRIBUTION = """# Attribution

The gestures marked `source: captures` in provenance.yaml are derived from captured human
motion, with the source files, their SHA-256 and the spans listed there:

- the Bandai-Namco-Research-Motiondataset (Kobayashi et al., "A Motion Matching-based Framework
  for Controllable Gesture Synthesis from Speech", arXiv 2306.08861, 2023), licensed under
  Creative Commons Attribution-NonCommercial 4.0 International (CC BY-NC 4.0):
  https://creativecommons.org/licenses/by-nc/4.0/ . The derived joint trajectories may be used
  for non-commercial purposes only, with this attribution kept beside them;
- the MSRC-12 Kinect Gesture Dataset (Fothergill, Mentis, Kohli, Nowozin, "Instructing People
  for Training Gestural Interactive Systems", CHI 2012, Microsoft Research), under its
  licence for non-commercial research use.

The other gestures are rendered from this project's own keyframe files under database/gestures/.
"""


def build_environment() -> dict:
    """What built the database: the code commit (and whether the tree had changes) and the
    numeric libraries' versions, so a rebuild can be compared like with like."""
    import subprocess

    import numba
    import scipy

    repo = Path(__file__).resolve().parents[2]
    env = {"numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__}
    try:
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--", "rmdb_runtime",
                                "database/build.yaml", "database/gestures"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        env["code_commit"] = commit + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        env["code_commit"] = "unknown (not a git checkout)"
    return env


def _variations(g) -> tuple[list[dict], tuple[str, ...]]:
    """Parameter sets for the authored gesture g (`examples: hand_grid` ones: `hand_examples`): a grid
    over its Table 3.2 parameters, else over amplitude and timing; at least MIN_EXAMPLES.
    One-hand gestures are stored left-handed; synthesis mirrors them for the right."""
    params = {k: p for k, p in g.parameters.items() if k not in ("speed", "side", "repeats", "alpha", "amplitude")}
    if params:
        per = max(2, int(np.ceil(MIN_EXAMPLES ** (1.0 / len(params)))))
        axes = {k: np.linspace(p.lower + 0.1 * (p.upper - p.lower), p.upper - 0.1 * (p.upper - p.lower), per)
                for k, p in params.items()}
        combos = [dict(zip(axes, vals)) for vals in itertools.product(*axes.values())]
        if g.one_hand:
            combos = [dict(c, side=1.0) for c in combos]
        return [{k: float(v) for k, v in c.items()} for c in combos], tuple(axes)
    knobs = [k for k in VARIATION_KNOBS if k in g.parameters]
    if "amplitude" in knobs:
        a = g.parameters["amplitude"]
        amps = np.linspace(max(a.lower, 0.7 * a.default), min(a.upper, 1.2 * a.default), 5)
        speeds = [0.9, 1.1] if "speed" in knobs else [None]
        combos = [{"amplitude": float(x), **({"speed": s} if s else {})} for x in amps for s in speeds]
    else:
        combos = [{"speed": float(s)} for s in np.linspace(0.8, 1.25, MIN_EXAMPLES)] if "speed" in knobs else [{}]
    if g.one_hand and "side" in g.parameters:
        combos = [dict(c, side=1.0) for c in combos]
    return combos, tuple(k for k in ("amplitude", "speed") if combos and k in combos[0])




def hand_examples(robot, library, name: str, grid: np.ndarray):
    """Examples of a one-hand reaching gesture (POINT, PUNCH) with the left hand at each grid
    point at the key pose: the authored keyframes aim the arm along the shoulder->point ray
    and look at the point; DTW aligns them to the one nearest the grid's centre; the key-pose
    IK (`key_pose.py`, spread over the stroke) then puts the hand on the point, so the
    example's parameter, measured by FK, is where its hand is. Returns (rendered reference,
    frames (E, T, D), combos)."""
    from ..robot.kinematics import marker
    from ..motion.gaze import angles_toward
    from ..motion.key_pose import correct_key_pose

    g = library.keyframes[name]
    shoulder = marker(robot, robot.neutral[None], "shoulder_l")[0]
    head = marker(robot, robot.neutral[None], "head")[0]
    combos = []
    for p in grid:
        d = (p - shoulder) / np.linalg.norm(p - shoulder)
        far = shoulder + FAR_M * d
        c = {k: float(np.clip(v, g.parameters[k].lower, g.parameters[k].upper))
             for k, v in zip("xyz", far)}
        look = dict(zip(("phi", "theta"), angles_toward(p, head)))
        c.update({k: float(np.clip(v, g.parameters[k].lower, g.parameters[k].upper))
                  for k, v in look.items() if k in g.parameters})
        combos.append(dict(c, side=1.0))
    rendered = [library.render_keyframes(name, c) for c in combos]
    centre = grid.mean(axis=0)
    ref = rendered[int(np.argmin(np.linalg.norm(grid - centre, axis=1)))]
    frames = np.array([warp_to(ref.positions, r.positions) for r in rendered])
    frames = correct_key_pose(robot, frames, ref.channels, ref.key_frames[0], grid, iters=HAND_IK_ITERATIONS)
    return ref, frames, combos








def build_authored(robot, library, skip=(), progress=print, checker=None) -> tuple[list[GestureEntry], dict]:
    """Authored gestures with variations; with a `checker`, examples that self-collide
    anywhere are left out and listed (`rejected_examples` in their provenance)."""
    entries, prov = [], {}
    for name in library.names():
        if name in skip:
            continue
        g = library.keyframes[name]
        if g.database.examples == "hand_grid":
            ref, frames, combos = hand_examples(robot, library, name, hand_grid())
            knob_names = ()
        else:
            combos, knob_names = _variations(g)
            ref = library.render_keyframes(name, {})
            rendered = [library.render_keyframes(name, c) for c in combos]
            frames = np.array([warp_to(ref.positions, r.positions) for r in rendered])
        key = ref.key_frames[0] if ref.key_frames else stroke_start_frame(ref.positions)
        q = robot.full_frames(ref.channels, frames[:, key])
        measured = measured_parameters(robot, g, q)
        if measured is not None:
            params = measured
            pnames = g.database.parameter_names
        else:
            params = np.array([[c.get(k, np.nan) for k in knob_names] for c in combos]).reshape(len(combos), -1)
            pnames = tuple(f"variation_{k}" for k in knob_names)
        sources = tuple(f"{g.path.name} " + ", ".join(f"{k}={v:.3f}" for k, v in c.items()) for c in combos)
        bad = colliding_examples(robot, checker, ref.channels, frames)
        rejected = [sources[k] for k in np.flatnonzero(bad)]
        if bad.all():
            raise RmdbError(f"{g.path}: every example self-collides")
        frames, params = frames[~bad], params[~bad]
        sources = tuple(src for src, b in zip(sources, bad) if not b)
        entries.append(GestureEntry(name, tuple(robot.channels[c].name for c in ref.channels), frames, key,
                                    params, pnames, sources, ref.rate_hz, "authored",
                                    g.cycle_frames(robot, ref.rate_hz)))
        prov[name] = {"source": "authored keyframes", "file": f"database/gestures/{g.path.name}",
                      "examples": len(frames), "varied": list(combos[0].keys()) if combos else []}
        if rejected:
            prov[name]["rejected_examples"] = [f"{r}: self-collides" for r in rejected]
        progress(f"{name}: {len(frames)} authored examples"
                 + (f" ({len(rejected)} self-colliding left out)" if rejected else ""))
    return entries, prov


def checked_entries(entries: list[GestureEntry], robot) -> tuple[list[GestureEntry], dict[str, str]]:
    """The entries that pass the load-time checks (`entry_check.py`: finite, in range, a key
    frame that leaves the gesture something to play), and the others' reasons by name: the
    build never writes an entry the library would refuse."""
    good, refused = [], {}
    for entry in entries:
        try:
            check_entry(entry, robot)
        except EntryError as exc:
            refused[entry.name] = str(exc)
            continue
        good.append(entry)
    return good, refused


def build(out_dir: str | Path, spec, robot, library, progress=print, only=None, index=None,
          jobs: int | None = None) -> dict:
    """The whole database from a BuildSpec (`build_spec.py`); files written atomically. With
    `only` (gesture names), just those captured gestures are (re)built and their provenance
    replaced; the rest of the directory is kept (`rmdb db add-gesture`). The captures are read
    and the captured gestures retargeted over `jobs` processes (default: every core)."""
    import os
    import time

    import yaml

    t0 = time.perf_counter()
    out = output_directory(out_dir)
    from ..robot.collision import SelfCollisionChecker

    jobs = jobs or os.cpu_count() or 1
    checker = SelfCollisionChecker(robot)
    phases = {}          # per stage: wall seconds, and this process's CPU seconds (workers' not counted)
    mark = [time.perf_counter(), time.process_time()]

    def phase(name: str) -> None:
        now = [time.perf_counter(), time.process_time()]
        phases[name] = {"wall_s": round(now[0] - mark[0], 1), "cpu_s": round(now[1] - mark[1], 1)}
        mark[:] = now

    search = None
    if any(only is None or n in only for n in spec.captured):
        search = capture_search(spec, index, jobs)
    phase("captures_read_and_searched")
    timings = getattr(search[1], "timings_s", None) if search else None
    if timings:              # of which the index (model fit and window histograms, serial)
        phases["captures_read_and_searched"]["index_wall_s"] = round(timings["index"], 1)
    entries, prov, hashes, skipped, rejected = build_captured(robot, spec, library, progress, checker, only,
                                                              search=search, jobs=jobs)
    phase("captured_gestures")
    if only is None:
        e, p = build_authored(robot, library, skip={x.name for x in entries}, progress=progress, checker=checker)
        entries += e
        prov.update(p)
        phase("authored_gestures")
    entries, refused = checked_entries(entries, robot)
    for entry in entries:
        save_entry(out, entry)
    for name, why in refused.items():
        prov.pop(name, None)
        (out / f"{name}.npz").unlink(missing_ok=True)     # no stale entry left to be played
        progress(f"rejected gesture {name}: {why}")
    doc = {"gestures": prov, "skipped_captures": [{"file": f, "reason": r} for f, r in skipped],
           "rejected_spans": rejected, "attribution": spec.attribution, "source_files_sha256": hashes,
           "built_with": build_environment(), **({"rejected_gestures": refused} if refused else {})}
    old_path = out / "provenance.yaml"
    if only is not None and old_path.exists():        # one gesture added: the others' record stays
        old = yaml.safe_load(old_path.read_text()) or {}
        old.setdefault("gestures", {}).update(prov)
        old.setdefault("source_files_sha256", {}).update(hashes)
        old["rejected_spans"] = [r for r in old.get("rejected_spans", []) if r["gesture"] not in prov] + rejected
        old.setdefault("added_gestures_built_with", {}).update({n: doc["built_with"] for n in prov})
        doc = old
    else:
        doc["build_s"] = round(time.perf_counter() - t0, 1)
    write_provenance(out, doc)
    from ..atomic import atomic_write_text

    atomic_write_text(out / "ATTRIBUTION.md", ATTRIBUTION)
    for r in rejected:
        progress(f"rejected {r['gesture']} span {r['span']}: {r['reason'].replace('_', ' ')} "
                 f"(retargeting error {r['error_m']} m)")
    return {"out": str(out), "gestures": {e.name: e.n_examples for e in entries},
            "captured": {n: {k: v for k, v in p.items() if k not in ("data",)} for n, p in prov.items()
                         if p.get("source") == "captures"},
            "skipped": len(skipped), "rejected_spans": len(rejected), "rejected_gestures": refused,
            "build_s": round(time.perf_counter() - t0, 1), "jobs": jobs,
            "phases": phases}
