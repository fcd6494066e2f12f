"""From a file (or a directory) to registered 30 Hz `MarkerSequence`s in the robot's frame.

`FORMAT:PATH` names a source on the command line: `bvh:`, `c3d:`, `kinect:` (a Kinect CSV)
and `msrc12:` (a directory of MSRC-12 CSVs with tagstreams). A bare path is told by its
extension.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ...errors import MocapError
from .bvh import forward_kinematics, parse_bvh
from .c3d_file import read_c3d
from .kinect_csv import read_kinect_csv
from .marker_sequence import MarkerSequence, fill_gaps, resample, resample_timestamps
from .registration import register_top_view
from .skeleton_map import SUBSETS, SkeletonMap, guess_map, load_skeleton_map

FORMATS = ("bvh", "c3d", "kinect", "msrc12")
_EXTENSIONS = {".bvh": "bvh", ".c3d": "c3d", ".csv": "kinect"}
_C3D_UNITS_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass(frozen=True)
class LoadOptions:
    rate_hz: float = 30.0              # the database rate
    max_gap_s: float = 0.5             # interpolate untracked runs up to this long; longer stay NaN
    register: bool = True              # appendix A onto the robot's neutral markers
    max_dissimilarity_m: float = 0.25  # reject a capture whose registration residual is larger
    skeleton: str | None = None        # mapping name or file; None: guess from marker names


def parse_source(text: str) -> tuple[str, Path]:
    """'msrc12:DIR' -> ('msrc12', Path('DIR')); a bare path -> format from its extension."""
    fmt, sep, rest = text.partition(":")
    if sep and fmt.lower() in FORMATS:
        return fmt.lower(), Path(rest)
    path = Path(text)
    if sep and fmt.isalnum() and not path.exists():   # 'wav:FILE': the prefix is what is wrong
        raise MocapError(Path(rest), f"unknown format prefix {fmt + ':'!r}; one of "
                                     f"{', '.join(f + ':' for f in FORMATS)}")
    if path.is_dir():
        raise MocapError(path, f"a directory needs a format prefix ({', '.join(f + ':' for f in FORMATS)})")
    fmt = _EXTENSIONS.get(path.suffix.lower())
    if fmt is None:
        raise MocapError(path, f"unknown capture format {path.suffix!r}; prefix one of {', '.join(FORMATS)}")
    return fmt, path


def _robot_markers() -> dict[str, np.ndarray]:
    from ...robot.description import DEFAULT_DESCRIPTION, load_description
    from ...robot.kinematics import marker_positions

    robot = load_description(DEFAULT_DESCRIPTION)
    pts = marker_positions(robot, robot.neutral[None])[0]
    return {name: pts[k] for k, (name, _f, _o) in enumerate(robot.markers)}


_ROBOT_MARKERS: dict | None = None


def robot_markers() -> dict[str, np.ndarray]:
    global _ROBOT_MARKERS
    if _ROBOT_MARKERS is None:
        _ROBOT_MARKERS = _robot_markers()
    return _ROBOT_MARKERS


def _raw(path: Path, fmt: str, opts: LoadOptions):
    """(marker names, (T, N, 3) in file units and axes, rate_hz or times, mapping)."""
    if fmt == "bvh":
        data = parse_bvh(path)
        names, pos = forward_kinematics(data)
        mapping = load_skeleton_map(opts.skeleton) if opts.skeleton else guess_map(names, path)
        return names, pos, 1.0 / data.frame_time_s, None, mapping
    if fmt in ("kinect", "msrc12"):
        mapping = load_skeleton_map(opts.skeleton or "msrc12-kinect")
        if not mapping.columns:
            raise MocapError(mapping.path, "a Kinect mapping needs key 'columns' (the joint order)")
        data = read_kinect_csv(path, len(mapping.columns))
        return list(mapping.columns), data.joints_m, None, data.times_s, mapping
    if fmt == "c3d":
        labels, pos, rate_hz, units = read_c3d(path)
        mapping = load_skeleton_map(opts.skeleton) if opts.skeleton else guess_map(labels, path)
        scale = _C3D_UNITS_M.get(units.lower())
        if scale is None:
            raise MocapError(path, f"POINT:UNITS {units!r} is not mm, cm or m")
        # the mapping's unit_m is for its native format; C3D says its own units
        mapping = replace(mapping, unit_m=scale)
        return labels, pos, rate_hz, None, mapping
    raise MocapError(path, f"unknown format {fmt!r}")


def load_capture(path: str | Path, fmt: str | None = None, opts: LoadOptions = LoadOptions()) -> MarkerSequence:
    path = Path(path)
    if fmt is None:
        fmt, path = parse_source(str(path))
    if not path.is_file():
        raise MocapError(path, "no such file")
    names, pos, rate_hz, times_s, mapping = _raw(path, fmt, opts)
    missing = [m for m in mapping.markers if m not in names]
    if missing:
        raise MocapError(path, f"markers {missing} of mapping {mapping.name!r} are not in the file")
    idx = [list(names).index(m) for m in mapping.markers]
    p = mapping.to_subject_frame(pos[:, idx])
    if times_s is not None:
        p = resample_timestamps(times_s, p, opts.rate_hz, opts.max_gap_s)
    else:
        p = fill_gaps(p, rate_hz, opts.max_gap_s)
        p = resample(p, rate_hz, opts.rate_hz)
    p = fill_gaps(p, opts.rate_hz, opts.max_gap_s)
    if p.shape[0] < 2:
        raise MocapError(path, "fewer than two frames")
    seq = MarkerSequence(p, opts.rate_hz, mapping.markers, source=str(path), skeleton=mapping.name,
                         subsets={s: mapping.subsets[s] for s in SUBSETS},
                         end_effectors=mapping.end_effectors)
    if opts.register:
        seq = register(seq, mapping, opts.max_dissimilarity_m)
    return seq


def register(seq: MarkerSequence, mapping: SkeletonMap, max_dissimilarity_m: float) -> MarkerSequence:
    """Appendix A on the capture's median pose; raises when the residual exceeds the threshold."""
    ok = seq.tracked()
    if not ok.any():
        raise MocapError(seq.source, "no tracked frame to register")
    pairs = list(mapping.registration.items())
    human = np.median(seq.positions_m[ok][:, seq.indices([m for m, _ in pairs])], axis=0)
    rm = robot_markers()
    unknown = [r for _, (r, _w) in pairs if r not in rm]
    if unknown:
        raise MocapError(mapping.path, f"registration names robot markers {unknown} the description lacks")
    robot = np.array([rm[r] for _, (r, _w) in pairs])
    weights = np.array([w for _, (_r, w) in pairs])
    t = register_top_view(robot, human, weights)
    if t.dissimilarity_m > max_dissimilarity_m:
        raise MocapError(seq.source, f"registration dissimilarity {t.dissimilarity_m:.3f} m exceeds "
                                     f"{max_dissimilarity_m:.3f} m (appendix A): capture rejected")
    return seq.with_positions(t.apply(seq.positions_m))


@dataclass
class LoadedSet:
    sequences: list[MarkerSequence] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)   # (file, reason)


def load_directory(directory: str | Path, fmt: str, opts: LoadOptions = LoadOptions(),
                   pattern: str | None = None, progress=None) -> LoadedSet:
    """Every capture under `directory`; a malformed or rejected file is skipped and listed."""
    directory = Path(directory)
    if not directory.is_dir():
        raise MocapError(directory, "no such directory")
    ext = {"bvh": "*.bvh", "c3d": "*.c3d", "kinect": "*.csv", "msrc12": "*.csv"}[fmt]
    files = sorted(directory.glob(pattern or ext))
    out = LoadedSet()
    for k, f in enumerate(files):
        try:
            out.sequences.append(load_capture(f, "kinect" if fmt == "msrc12" else fmt, opts))
        except MocapError as exc:
            out.skipped.append((str(f), str(exc)))
        if progress is not None:
            progress(k + 1, len(files))
    return out
