"""Per-skeleton mapping files: which capture markers form the torso / left-arm / right-arm
subsets (Fig. 3.2, 4.9), which are the end effectors, how the file's axes and units map onto
the subject frame, and which markers pair with the robot's for registration (appendix A)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import MocapError
from ...yamlio import read_yaml

SKELETON_DIR = Path(__file__).resolve().parent / "skeletons"
SUBSETS = ("torso", "arm_l", "arm_r")


@dataclass(frozen=True)
class SkeletonMap:
    name: str
    path: str
    unit_m: float
    axis_sign: np.ndarray          # (3,) +-1
    axis_index: np.ndarray         # (3,) source axis for subject x, y, z
    subsets: dict                  # subset -> tuple of marker names
    end_effectors: tuple[str, ...]
    registration: dict             # marker -> (robot marker, weight)
    columns: tuple[str, ...] = ()  # Kinect CSV joint order
    retarget: dict = None          # robot marker -> capture marker, for retargeting

    @property
    def markers(self) -> tuple[str, ...]:
        """Every marker the features or the registration use, without repeats."""
        seen: dict[str, None] = {}
        for s in SUBSETS:
            seen.update(dict.fromkeys(self.subsets[s]))
        seen.update(dict.fromkeys(self.end_effectors))
        seen.update(dict.fromkeys(self.registration))
        seen.update(dict.fromkeys((self.retarget or {}).values()))
        return tuple(seen)

    def to_subject_frame(self, positions: np.ndarray) -> np.ndarray:
        """File axes and units -> subject frame in metres."""
        return positions[..., self.axis_index] * self.axis_sign * self.unit_m

    def matches(self, names) -> bool:
        return set(self.markers) <= set(names)




def load_skeleton_map(name_or_path: str | Path) -> SkeletonMap:
    """The mapping file (a shipped name or a path), parsed once per version of the file: every
    capture loaded asks for its mapping (a build reads ~850 of them), and an edited file is
    read again."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SKELETON_DIR / f"{name_or_path}.yaml"
    if not path.exists():
        known = ", ".join(sorted(p.stem for p in SKELETON_DIR.glob("*.yaml")))
        raise MocapError(path, f"no such skeleton mapping (shipped: {known})")
    st = path.stat()
    return _parse_map(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=32)
def _parse_map(path: Path, _mtime_ns: int, _size: int) -> SkeletonMap:
    """One mapping file, parsed once per version of it (YAML parsing cost as much as reading
    a Kinect capture, and every capture file of a directory names the same mapping)."""
    doc = read_yaml(path, "skeleton mapping", MocapError)
    if not isinstance(doc, dict):
        raise MocapError(path, "a skeleton mapping is a YAML mapping")

    def need(key, kind):
        if key not in doc or not isinstance(doc[key], kind):
            raise MocapError(path, f"key {key!r} missing or not a {kind.__name__}")
        return doc[key]

    axes = need("axes", list)
    if len(axes) != 3:
        raise MocapError(path, "key 'axes' needs three entries such as [-x, y, -z]")
    sign, index = [], []
    for a in axes:
        a = str(a).strip()
        s = -1.0 if a.startswith("-") else 1.0
        ax = a.lstrip("+-")
        if ax not in ("x", "y", "z"):
            raise MocapError(path, f"key 'axes': {a!r} is not one of x, y, z, -x, -y, -z")
        sign.append(s)
        index.append("xyz".index(ax))
    if sorted(index) != [0, 1, 2]:
        raise MocapError(path, "key 'axes' must use each of x, y, z once")
    subsets = need("subsets", dict)
    for s in SUBSETS:
        if s not in subsets or not subsets[s]:
            raise MocapError(path, f"key 'subsets.{s}' missing or empty")
    effectors = need("end_effectors", list)
    if len(effectors) != len(SUBSETS):
        raise MocapError(path, "key 'end_effectors' needs one marker per subset (torso, arm_l, arm_r)")
    reg = need("registration", dict)
    registration = {}
    for marker, spec in reg.items():
        if not isinstance(spec, dict) or "robot" not in spec:
            raise MocapError(path, f"key 'registration.{marker}' needs 'robot' (and optional 'weight')")
        registration[str(marker)] = (str(spec["robot"]), float(spec.get("weight", 1.0)))
    if len(registration) < 2:
        raise MocapError(path, "key 'registration' needs at least two marker pairs")
    unit = doc.get("unit_m", 1.0)
    if not isinstance(unit, (int, float)) or unit <= 0:
        raise MocapError(path, "key 'unit_m' must be a positive number")
    return SkeletonMap(
        name=str(doc.get("name", path.stem)), path=str(path), unit_m=float(unit),
        axis_sign=_frozen(np.array(sign)), axis_index=_frozen(np.array(index)),
        subsets={s: tuple(map(str, subsets[s])) for s in SUBSETS},
        end_effectors=tuple(map(str, effectors)), registration=registration,
        columns=tuple(map(str, doc.get("columns", ()))),
        retarget=_retarget_section(path, doc.get("retarget")),
    )


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)          # one parsed mapping is shared by every capture that names it
    return a


def _retarget_section(path, section) -> dict:
    if section is None:
        return {}
    if not isinstance(section, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in section.items()):
        raise MocapError(path, "key 'retarget' maps robot markers to capture markers (strings)")
    return dict(section)


def shipped_maps() -> list[SkeletonMap]:
    return [load_skeleton_map(p) for p in sorted(SKELETON_DIR.glob("*.yaml"))]


def guess_map(names, path) -> SkeletonMap:
    """The shipped mapping whose markers the capture has (first match by file name order)."""
    for m in shipped_maps():
        if m.matches(names):
            return m
    raise MocapError(path, "no shipped skeleton mapping fits its markers "
                           f"({', '.join(list(names)[:8])}...); pass --skeleton FILE")
