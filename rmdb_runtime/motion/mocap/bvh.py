"""BVH reader for any skeleton: parse the hierarchy, then forward kinematics over all frames.

Conventions (those of MotionBuilder, Xsens MVN and the Bandai-Namco exports): rotation
channels are intrinsic Euler angles in degrees applied in the listed order (R = R1 R2 R3);
a joint with position channels takes them as its local translation instead of its OFFSET
(for a root with OFFSET 0 the two readings agree). End Sites become markers named
`<parent>_end`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import MocapError
from .text_values import first_non_number


@dataclass
class BvhJoint:
    name: str
    parent: int                      # index into the joint list, -1 for the root
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    channel_start: int = 0           # first column of this joint in a MOTION row


@dataclass
class BvhData:
    joints: list[BvhJoint]
    frame_time_s: float
    values: np.ndarray               # (T, total channels)
    path: str


def _tokens_with_lines(text: str):
    for line_no, line in enumerate(text.splitlines(), start=1):
        for tok in line.replace("{", " { ").replace("}", " } ").split():
            yield tok, line_no


def parse_bvh(path: str | Path) -> BvhData:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError as exc:
        raise MocapError(path, f"not a text BVH file ({exc.reason} at byte {exc.start})") from None
    lines = text.splitlines()
    if not text.strip():
        raise MocapError(path, "empty file")
    try:
        motion_line = next(i for i, ln in enumerate(lines) if ln.strip().upper() == "MOTION")
    except StopIteration:
        raise MocapError(path, "no MOTION section (truncated file?)", len(lines)) from None
    joints = _parse_hierarchy(path, "\n".join(lines[:motion_line]))
    n_channels = sum(len(j.channels) for j in joints)
    header = {}
    row = motion_line + 1
    for key in ("frames", "frame time"):
        if row >= len(lines):
            raise MocapError(path, f"missing '{key.title()}:' line (truncated file?)", row + 1)
        k, _, v = lines[row].partition(":")
        if k.strip().lower() != key:
            raise MocapError(path, f"expected '{key.title()}:', got {lines[row].strip()[:40]!r}", row + 1)
        try:
            header[key] = float(v)
        except ValueError:
            raise MocapError(path, f"bad {key} value {v.strip()!r}", row + 1) from None
        row += 1
    n_frames = int(header["frames"])
    frame_time_s = header["frame time"]
    if n_frames <= 0:
        raise MocapError(path, "no frames", motion_line + 2)
    if not frame_time_s > 0:
        raise MocapError(path, f"frame time must be positive, got {frame_time_s}", motion_line + 3)
    body = lines[row:row + n_frames]
    if len(body) < n_frames or (body and not body[-1].strip()):
        got = sum(1 for ln in body if ln.strip())
        raise MocapError(path, f"truncated: header says {n_frames} frames, file has {got}",
                         row + got + 1)
    values = np.empty((n_frames, n_channels))
    for k, ln in enumerate(body):
        parts = ln.split()
        if len(parts) != n_channels:
            raise MocapError(path, f"frame {k} has {len(parts)} values, the hierarchy needs {n_channels}",
                             row + k + 1)
        try:
            values[k] = [float(p) for p in parts]
        except ValueError:
            bad = first_non_number(parts)
            raise MocapError(path, f"frame {k}: {bad!r} is not a number", row + k + 1) from None
    if not np.isfinite(values).all():
        k = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
        raise MocapError(path, f"frame {k} holds NaN or infinite values", row + k + 1)
    return BvhData(joints, frame_time_s, values, str(path))



def _parse_hierarchy(path, text: str) -> list[BvhJoint]:
    toks = list(_tokens_with_lines(text))
    joints: list[BvhJoint] = []
    stack: list[int] = []
    pending: BvhJoint | None = None
    column = 0
    i = 0

    def need(n):
        if i + n >= len(toks):
            raise MocapError(path, "hierarchy ends early", toks[-1][1] if toks else 1)

    while i < len(toks):
        tok, line = toks[i]
        up = tok.upper()
        if up == "HIERARCHY":
            i += 1
        elif up in ("ROOT", "JOINT"):
            need(1)
            parent = stack[-1] if stack else -1
            if up == "JOINT" and parent < 0:
                raise MocapError(path, "JOINT outside ROOT", line)
            pending = BvhJoint(toks[i + 1][0], parent, np.zeros(3))
            i += 2
        elif up == "END":
            need(1)
            if not stack:
                raise MocapError(path, "End Site outside a joint", line)
            pending = BvhJoint(joints[stack[-1]].name + "_end", stack[-1], np.zeros(3))
            i += 2
        elif tok == "{":
            if pending is None:
                raise MocapError(path, "unexpected '{'", line)
            joints.append(pending)
            stack.append(len(joints) - 1)
            pending = None
            i += 1
        elif tok == "}":
            if not stack:
                raise MocapError(path, "unbalanced '}'", line)
            stack.pop()
            i += 1
        elif up == "OFFSET":
            if not stack:
                raise MocapError(path, "OFFSET outside a joint", line)
            need(3)
            try:
                joints[stack[-1]].offset = np.array([float(toks[i + k][0]) for k in (1, 2, 3)])
            except (ValueError, IndexError):
                raise MocapError(path, "OFFSET needs three numbers", line) from None
            i += 4
        elif up == "CHANNELS":
            if not stack:
                raise MocapError(path, "CHANNELS outside a joint", line)
            need(1)
            try:
                n = int(toks[i + 1][0])
            except ValueError:
                raise MocapError(path, f"bad channel count {toks[i + 1][0]!r}", line) from None
            if n < 0:
                raise MocapError(path, f"bad channel count {n}", line)
            need(1 + n)
            names = [toks[i + 2 + k][0] for k in range(n)]
            for nm in names:
                if nm.lower() not in _CHANNELS:
                    raise MocapError(path, f"unknown channel {nm!r}", line)
            j = joints[stack[-1]]
            j.channels = [nm.lower() for nm in names]
            j.channel_start = column
            column += n
            i += 2 + n
        else:
            raise MocapError(path, f"unexpected token {tok!r} in HIERARCHY", line)
    if stack:
        raise MocapError(path, "hierarchy not closed (missing '}')", toks[-1][1] if toks else 1)
    if not joints:
        raise MocapError(path, "no ROOT joint", 1)
    return joints


_CHANNELS = {"xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"}


def _axis_rotations(axis: str, angle_rad: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    o, z = np.ones_like(c), np.zeros_like(c)
    if axis == "x":
        m = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == "y":
        m = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        m = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.moveaxis(np.array(m), (0, 1), (-2, -1))


def forward_kinematics(data: BvhData) -> tuple[list[str], np.ndarray]:
    """World positions of every joint and end site: names, (T, J, 3) in file units."""
    t_count = data.values.shape[0]
    n = len(data.joints)
    world_r = np.empty((n, t_count, 3, 3))
    world_p = np.empty((n, t_count, 3))
    for k, j in enumerate(data.joints):
        local_r = np.broadcast_to(np.eye(3), (t_count, 3, 3)).copy()
        local_t = np.broadcast_to(j.offset, (t_count, 3)).copy()
        has_pos = False
        for c, ch in enumerate(j.channels):
            col = data.values[:, j.channel_start + c]
            if ch.endswith("position"):
                if not has_pos:
                    local_t[:] = 0.0
                    has_pos = True
                local_t[:, "xyz".index(ch[0])] = col
            else:
                local_r = local_r @ _axis_rotations(ch[0], np.deg2rad(col))
        if j.parent < 0:
            world_r[k], world_p[k] = local_r, local_t
        else:
            pr = world_r[j.parent]
            world_p[k] = world_p[j.parent] + np.einsum("tij,tj->ti", pr, local_t)
            world_r[k] = pr @ local_r
    return [j.name for j in data.joints], np.moveaxis(world_p, 0, 1)
