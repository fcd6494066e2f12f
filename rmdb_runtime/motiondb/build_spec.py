"""The build specification of `rmdb db build` (`database/build.yaml`): which captures to search,
which gestures come from them (a reference clip each, optional labelled clips), the retargeting
error above which a span is rejected, and the attribution the captures need. Every key is
checked; an error names the file and the key."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import RmdbError
from ..yamlio import read_yaml
from ..motion.mocap.load import FORMATS

_CLIP = re.compile(r"^(?P<fmt>[a-z0-9]+):(?P<path>.+?)(?:@(?P<a>[0-9.]+)-(?P<b>[0-9.]+))?$")


@dataclass(frozen=True)
class Clip:
    fmt: str
    path: Path
    start_s: float | None = None
    end_s: float | None = None

    def __str__(self) -> str:
        span = f"@{self.start_s:.2f}-{self.end_s:.2f}s" if self.start_s is not None else ""
        return f"{self.path.name}{span}"


@dataclass
class CapturedGesture:
    name: str
    reference: Clip
    examples: int
    label: str | None = None
    labelled: list[Clip] = field(default_factory=list)


@dataclass
class BuildSpec:
    path: Path
    captures: list[tuple[str, Path, str | None]]      # (format, directory, skeleton)
    captured: dict[str, CapturedGesture]
    retarget_max_error_m: float
    attribution: str


def _clip(text, root: Path, where: str) -> Clip:
    m = _CLIP.match(str(text)) if isinstance(text, str) else None
    if not m or m["fmt"] not in FORMATS:
        raise RmdbError(f"{where}: expected FORMAT:FILE[@start_s-end_s] with FORMAT one of "
                        f"{', '.join(FORMATS)}, got {text!r}")
    a, b = (float(m["a"]), float(m["b"])) if m["a"] is not None else (None, None)
    if a is not None and b <= a:
        raise RmdbError(f"{where}: the span must end after it starts, got {a}-{b}")
    fmt = "kinect" if m["fmt"] == "msrc12" else m["fmt"]
    return Clip(fmt, (root / m["path"]).resolve(), a, b)


def load_build_spec(path: str | Path, data_root: str | Path) -> BuildSpec:
    path, root = Path(path), Path(data_root)
    doc = read_yaml(path, "build specification", RmdbError)
    if not isinstance(doc, dict):
        raise RmdbError(f"{path}: expected a mapping")
    unknown = set(doc) - {"captures", "captured", "retarget_max_error_m", "attribution"}
    if unknown:
        raise RmdbError(f"{path}: unknown key(s) {sorted(unknown)}")
    captures = []
    for k, c in enumerate(doc.get("captures") or []):
        where = f"{path}: captures[{k}]"
        if not isinstance(c, dict) or "source" not in c:
            raise RmdbError(f"{where}: expected {{source: FORMAT:DIR}}")
        fmt, _, rel = str(c["source"]).partition(":")
        if fmt not in FORMATS or not rel:
            raise RmdbError(f"{where}.source: expected FORMAT:DIR with FORMAT one of {', '.join(FORMATS)}")
        captures.append((fmt, (root / rel).resolve(), c.get("skeleton")))
    captured = {}
    for name, g in (doc.get("captured") or {}).items():
        where = f"{path}: captured.{name}"
        if not isinstance(g, dict) or "reference" not in g:
            raise RmdbError(f"{where}: expected a mapping with a reference clip")
        examples = g.get("examples", 12)
        if isinstance(examples, bool) or not isinstance(examples, int) or examples < 1:
            raise RmdbError(f"{where}.examples: expected a positive integer, got {examples!r}")
        labelled = [_clip(c, root, f"{where}.labelled[{k}]") for k, c in enumerate(g.get("labelled") or [])]
        unknown = set(g) - {"reference", "examples", "label", "labelled"}
        if unknown:
            raise RmdbError(f"{where}: unknown key(s) {sorted(unknown)}")
        captured[str(name).upper()] = CapturedGesture(str(name).upper(), _clip(g["reference"], root, f"{where}.reference"),
                                                      examples, g.get("label"), labelled)
    err = doc.get("retarget_max_error_m", 0.08)
    if isinstance(err, bool) or not isinstance(err, (int, float)) or err <= 0:
        raise RmdbError(f"{path}: retarget_max_error_m: expected a positive number of metres, got {err!r}")
    return BuildSpec(path, captures, captured, float(err), str(doc.get("attribution", "")))
