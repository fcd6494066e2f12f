"""Pose files for `rmdb robot check`: a YAML mapping channel -> value (absolute, joint units);
unlisted channels are neutral. A top-level `pose:` key around the mapping is accepted too."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import DescriptionError
from ..yamlio import read_yaml
from .collision import SelfCollisionChecker


def load_pose_file(path: str | Path, robot) -> np.ndarray:
    path = Path(path)
    doc = read_yaml(path, "pose file", DescriptionError)
    if isinstance(doc, dict) and isinstance(doc.get("pose"), dict) and len(doc) == 1:
        doc = doc["pose"]
    if not isinstance(doc, dict):
        raise DescriptionError(f"{path}: expected a mapping of channel name to value")
    q = robot.neutral
    names = set(robot.channel_names)
    for key, value in doc.items():
        if key not in names:
            raise DescriptionError(f"{path}: key {key!r}: no such channel in {robot.path.name}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise DescriptionError(f"{path}: key {key!r}: expected a finite number, got {value!r}")
        q[robot.index(key)] = float(value)
    return q


def check_pose(robot, q: np.ndarray) -> dict:
    """Limit violations and self-collisions (fast path, confirmed by FCL) of one pose."""
    checker = SelfCollisionChecker(robot)
    violations = [
        {"channel": c.name, "value": float(q[c.index]), "lower": c.lower, "upper": c.upper}
        for c in robot.channels if not (c.lower <= q[c.index] <= c.upper)]
    contacts = checker.contacts(q)
    fcl_pairs = {frozenset(p) for p in checker.fcl_contacts(q)}
    collisions = [{"links": [c.link_a, c.link_b], "penetration_m": c.clearance_m,
                   "fcl_agrees": frozenset((c.link_a, c.link_b)) in fcl_pairs} for c in contacts]
    return {"ok": not violations and not collisions, "limit_violations": violations,
            "collisions": collisions, "fcl_pairs": sorted(sorted(p) for p in fcl_pairs)}
