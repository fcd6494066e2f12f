"""Calibration between joint units and actuator commands, from the channel-map file.

The map also fixes the wire order of channels; `to_raw` returns values in wire order and
`from_raw` takes wire order back to the robot description's frame order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DriverError
from ..yamlio import read_yaml


@dataclass
class ChannelMap:
    path: Path
    wire_to_frame: np.ndarray  # wire slot i carries frame channel wire_to_frame[i]
    raw_lower: np.ndarray  # per wire slot
    raw_upper: np.ndarray
    lower: np.ndarray  # joint limits per wire slot
    upper: np.ndarray
    raw_max: int
    can: dict
    serial: dict

    @property
    def n_channels(self) -> int:
        return self.wire_to_frame.size

    def to_raw(self, frame: np.ndarray) -> np.ndarray:
        """Joint-unit frame (robot order) -> actuator values (wire order), saturated."""
        q = np.asarray(frame, dtype=float)[self.wire_to_frame]
        s = (q - self.lower) / (self.upper - self.lower)
        raw = self.raw_lower + s * (self.raw_upper - self.raw_lower)
        return np.clip(np.rint(raw), 0, self.raw_max).astype(np.uint8 if self.raw_max < 256 else np.uint16)

    def from_raw(self, raw: np.ndarray) -> np.ndarray:
        """Actuator values (wire order) -> joint-unit frame (robot order)."""
        raw = np.asarray(raw, dtype=float)
        s = (raw - self.raw_lower) / (self.raw_upper - self.raw_lower)
        q = np.empty(self.n_channels)
        q[self.wire_to_frame] = self.lower + s * (self.upper - self.lower)
        return q

    @property
    def resolution(self) -> np.ndarray:
        """Joint units per actuator step, in robot frame order (the quantisation error bound x2)."""
        step = np.empty(self.n_channels)
        step[self.wire_to_frame] = (self.upper - self.lower) / np.abs(self.raw_upper - self.raw_lower)
        return step


def load_channel_map(path: str | Path, robot) -> ChannelMap:
    path = Path(path)
    doc = read_yaml(path, "channel map", DriverError)
    if not isinstance(doc, dict) or not isinstance(doc.get("channels"), list):
        raise DriverError(f"{path}: expected a mapping with a 'channels' list")
    bits = doc.get("raw_bits", 8)
    if bits not in (8, 16):
        raise DriverError(f"{path}: raw_bits: expected 8 or 16, got {bits!r}")
    raw_max = (1 << bits) - 1
    order, lo, hi = [], [], []
    for i, ch in enumerate(doc["channels"]):
        where = f"{path}: channels[{i}]"
        try:
            order.append(robot.index(ch["name"]))
            lo.append(int(ch["raw_lower"]))
            hi.append(int(ch["raw_upper"]))
        except KeyError as exc:
            raise DriverError(f"{where}: {exc.args[0]}") from None
        except (TypeError, ValueError):
            raise DriverError(f"{where}: raw_lower/raw_upper must be integers") from None
        if not (0 <= lo[-1] <= raw_max and 0 <= hi[-1] <= raw_max) or lo[-1] == hi[-1]:
            raise DriverError(f"{where}: raw_lower/raw_upper must differ and lie in 0..{raw_max}")
    missing = set(range(robot.n_channels)) - set(order)
    if missing or len(order) != robot.n_channels:
        names = sorted(robot.channels[i].name for i in missing)
        raise DriverError(f"{path}: every channel must appear exactly once; missing {names}")
    wire = np.array(order, dtype=np.int64)
    return ChannelMap(path, wire, np.array(lo, float), np.array(hi, float),
                      robot.lower[wire], robot.upper[wire], raw_max,
                      dict(doc.get("can") or {}), dict(doc.get("serial") or {}))
