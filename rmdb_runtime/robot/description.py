"""The robot description: 42 actuated channels and the 26-DOF physical model (thesis 3.2).

Everything that is a property of the robot (channel order, limits, neutral pose, link lengths,
collision capsules) is read from one YAML file, never written as literals in code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DescriptionError
from ..paths import shipped
from ..yamlio import read_yaml

BODY_PARTS = ("face", "neck", "torso", "arm_l", "arm_r", "hand_l", "hand_r")


@dataclass(frozen=True)
class Channel:
    index: int
    name: str
    part: str
    unit: str
    lower: float
    upper: float
    velocity: float  # limit, unit/s
    neutral: float


@dataclass(frozen=True)
class Frame:
    name: str
    parent: int  # index into frames, -1 for the root
    origin_m: np.ndarray
    axis: np.ndarray | None  # unit vector in the parent frame, None for a fixed frame
    channel: int  # channel index driving the joint, -1 for a fixed frame


@dataclass(frozen=True)
class Capsule:
    name: str
    frame: int
    a_m: np.ndarray
    b_m: np.ndarray
    radius_m: float


@dataclass
class RobotDescription:
    name: str
    path: Path
    channels: list[Channel]
    frames: list[Frame]
    links: list[Capsule]
    allowed_pairs: set[frozenset[str]]
    markers: list[tuple[str, int, np.ndarray]]
    marker_subsets: dict[str, list[int]]
    end_effectors: list[int]
    example_poses: dict[str, np.ndarray] = field(default_factory=dict)
    collision_poses: dict[str, np.ndarray] = field(default_factory=dict)

    # ---- channel helpers -------------------------------------------------------------------
    @property
    def n_channels(self) -> int:
        return len(self.channels)

    @property
    def channel_names(self) -> list[str]:
        return [c.name for c in self.channels]

    @property
    def lower(self) -> np.ndarray:
        return np.array([c.lower for c in self.channels])

    @property
    def upper(self) -> np.ndarray:
        return np.array([c.upper for c in self.channels])

    @property
    def velocity_limit(self) -> np.ndarray:
        return np.array([c.velocity for c in self.channels])

    @property
    def neutral(self) -> np.ndarray:
        return np.array([c.neutral for c in self.channels])

    @property
    def model_channels(self) -> np.ndarray:
        """Channel indices of the physical model's joints (26), in frame order."""
        return np.array([f.channel for f in self.frames if f.channel >= 0], dtype=np.int64)

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{self.path}: no channel named {name!r}") from None

    def indices(self, names) -> np.ndarray:
        return np.array([self.index(n) for n in names], dtype=np.int64)

    def part_indices(self, *parts: str) -> np.ndarray:
        return np.array([c.index for c in self.channels if c.part in parts], dtype=np.int64)

    def pose(self, values: dict[str, float] | None = None) -> np.ndarray:
        """A full 42-channel frame: neutral, with `values` (channel name -> value) applied."""
        q = self.neutral
        for name, value in (values or {}).items():
            q[self.index(name)] = float(value)
        return q

    def full_frames(self, channels, values: np.ndarray) -> np.ndarray:
        """Full 42-channel frames (N, 42): neutral, with `values` (N, D) on `channels` (D,)."""
        values = np.asarray(values, dtype=float)
        q = np.repeat(self.neutral[None], len(values), axis=0)
        q[:, channels] = values
        return q

    def __post_init__(self):
        self._index = {c.name: c.index for c in self.channels}


def _fail(path: Path, where: str, msg: str) -> DescriptionError:
    return DescriptionError(f"{path}: {where}: {msg}")


def _vec3(path: Path, where: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _fail(path, where, f"expected three numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise _fail(path, where, f"expected three finite numbers, got {value!r}")
    return arr


def load_description(path: str | Path) -> RobotDescription:
    """Load and validate a robot description; errors name the file and the offending key."""
    path = Path(path)
    doc = read_yaml(path, "robot description", DescriptionError)
    if not isinstance(doc, dict):
        raise DescriptionError(f"{path}: expected a mapping at the top level")

    channels: list[Channel] = []
    seen: set[str] = set()
    for i, ch in enumerate(doc.get("channels") or []):
        where = f"channels[{i}]"
        try:
            c = Channel(
                index=i,
                name=str(ch["name"]),
                part=str(ch["part"]),
                unit=str(ch.get("unit", "rad")),
                lower=float(ch["lower"]),
                upper=float(ch["upper"]),
                velocity=float(ch["velocity"]),
                neutral=float(ch["neutral"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise _fail(path, where, f"bad or missing field ({exc})") from None
        if c.part not in BODY_PARTS:
            raise _fail(path, f"{where}.part", f"{c.part!r} is not one of {BODY_PARTS}")
        if c.name in seen:
            raise _fail(path, f"{where}.name", f"duplicate channel {c.name!r}")
        if not (c.lower < c.upper) or not (c.lower <= c.neutral <= c.upper):
            raise _fail(path, where, f"{c.name}: need lower < upper and neutral within them")
        if c.velocity <= 0:
            raise _fail(path, f"{where}.velocity", "must be positive")
        seen.add(c.name)
        channels.append(c)
    if not channels:
        raise _fail(path, "channels", "no channels")
    index = {c.name: c.index for c in channels}

    model = doc.get("model") or {}
    frames: list[Frame] = []
    frame_index: dict[str, int] = {}
    for i, fr in enumerate(model.get("frames") or []):
        where = f"model.frames[{i}]"
        name = fr.get("name")
        if not name or name in frame_index:
            raise _fail(path, f"{where}.name", f"missing or duplicate frame name {name!r}")
        parent = fr.get("parent")
        if parent is None:
            if frames:
                raise _fail(path, where, "only the first frame may be the root")
            parent_i = -1
        elif parent not in frame_index:
            raise _fail(path, f"{where}.parent", f"unknown (or later) frame {parent!r}")
        else:
            parent_i = frame_index[parent]
        origin = _vec3(path, f"{where}.origin_m", fr.get("origin_m", [0, 0, 0]))
        joint = fr.get("joint")
        axis, chan = None, -1
        if joint is not None:
            if joint not in index:
                raise _fail(path, f"{where}.joint", f"no channel named {joint!r}")
            axis = _vec3(path, f"{where}.axis", fr.get("axis"))
            norm = np.linalg.norm(axis)
            if norm == 0:
                raise _fail(path, f"{where}.axis", "zero axis")
            axis, chan = axis / norm, index[joint]
        frame_index[name] = i
        frames.append(Frame(name, parent_i, origin, axis, chan))

    links: list[Capsule] = []
    link_names: set[str] = set()
    for i, ln in enumerate(model.get("links") or []):
        where = f"model.links[{i}]"
        if ln.get("frame") not in frame_index:
            raise _fail(path, f"{where}.frame", f"unknown frame {ln.get('frame')!r}")
        try:
            radius = float(ln["radius_m"])
        except (KeyError, TypeError, ValueError):
            raise _fail(path, f"{where}.radius_m", "missing or not a number") from None
        if radius <= 0:
            raise _fail(path, f"{where}.radius_m", "must be positive")
        cap = Capsule(str(ln["name"]), frame_index[ln["frame"]],
                      _vec3(path, f"{where}.a_m", ln.get("a_m")),
                      _vec3(path, f"{where}.b_m", ln.get("b_m")), radius)
        link_names.add(cap.name)
        links.append(cap)

    allowed: set[frozenset[str]] = set()
    for i, pair in enumerate(model.get("allowed_pairs") or []):
        if not (isinstance(pair, list) and len(pair) == 2 and set(pair) <= link_names):
            raise _fail(path, f"model.allowed_pairs[{i}]", f"expected two link names, got {pair!r}")
        allowed.add(frozenset(pair))

    markers = []
    marker_index: dict[str, int] = {}
    for i, mk in enumerate(model.get("markers") or []):
        where = f"model.markers[{i}]"
        if mk.get("frame") not in frame_index:
            raise _fail(path, f"{where}.frame", f"unknown frame {mk.get('frame')!r}")
        marker_index[mk["name"]] = i
        markers.append((mk["name"], frame_index[mk["frame"]],
                        _vec3(path, f"{where}.offset_m", mk.get("offset_m", [0, 0, 0]))))
    subsets = {}
    for sub, names in (model.get("marker_subsets") or {}).items():
        missing = [n for n in names if n not in marker_index]
        if missing:
            raise _fail(path, f"model.marker_subsets.{sub}", f"unknown markers {missing}")
        subsets[sub] = [marker_index[n] for n in names]
    effectors = []
    for n in model.get("end_effectors") or []:
        if n not in marker_index:
            raise _fail(path, "model.end_effectors", f"unknown marker {n!r}")
        effectors.append(marker_index[n])

    desc = RobotDescription(
        name=str(doc.get("name", path.stem)), path=path, channels=channels, frames=frames,
        links=links, allowed_pairs=allowed, markers=markers, marker_subsets=subsets,
        end_effectors=effectors)
    for key in ("example_poses", "collision_poses"):
        poses = {}
        for pose_name, values in (doc.get(key) or {}).items():
            try:
                poses[pose_name] = desc.pose(values)
            except KeyError as exc:
                raise _fail(path, f"{key}.{pose_name}", str(exc.args[0])) from None
        setattr(desc, key, poses)
    return desc


DEFAULT_DESCRIPTION = shipped("database/robot.yaml")
