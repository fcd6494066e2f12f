"""The motion database on disk: one npz per gesture with its aligned examples, plus a
provenance file saying where every gesture came from. Loading never unpickles.

Per gesture (`<NAME>.npz`):
  channels     (D,) channel names the examples drive
  frames       (E, T, D) float32 aligned examples at `rate_hz`
  key_frame    index of the key pose in the aligned time base
  params       (E, P) each example's parameter measured at its key pose (P may be 0)
  param_names  (P,)
  sources      (E,) where each example came from (capture file and span, or authored variation)
  cycle        (3,) or (0,): (first frame after one pass of the repeated cycle, frames per
               cycle, repeats in the examples), so synthesis can play another count
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..atomic import atomic_open, atomic_write_text
from ..errors import RmdbError


@dataclass
class GestureEntry:
    name: str
    channels: tuple[str, ...]
    frames: np.ndarray
    key_frame: int
    params: np.ndarray
    param_names: tuple[str, ...]
    sources: tuple[str, ...]
    rate_hz: float = 30.0
    origin: str = ""            # "captures" | "authored"
    cycle: tuple[int, int, int] | None = None

    @property
    def n_examples(self) -> int:
        return int(self.frames.shape[0])


def save_entry(directory: str | Path, e: GestureEntry) -> Path:
    path = Path(directory) / f"{e.name}.npz"
    buf = io.BytesIO()
    np.savez_compressed(buf, channels=np.array(e.channels), frames=e.frames.astype(np.float32),
                        key_frame=np.array(e.key_frame), params=np.asarray(e.params, dtype=np.float64),
                        param_names=np.array(e.param_names, dtype=str), sources=np.array(e.sources),
                        rate_hz=np.array(e.rate_hz), origin=np.array(e.origin),
                        cycle=np.array(e.cycle if e.cycle else [], dtype=np.int64))
    with atomic_open(path, "wb") as fh:
        fh.write(buf.getvalue())
    return path


def load_entry(path: str | Path) -> GestureEntry:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            cycle = tuple(int(v) for v in z["cycle"]) if "cycle" in z.files and z["cycle"].size == 3 else None
            entry = GestureEntry(path.stem, tuple(str(c) for c in z["channels"]), z["frames"].astype(np.float64),
                                 int(z["key_frame"]), z["params"], tuple(str(p) for p in z["param_names"]),
                                 tuple(str(s) for s in z["sources"]), float(z["rate_hz"]), str(z["origin"]), cycle)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise RmdbError(f"{path}: not a gesture database file ({exc})") from None
    f = entry.frames
    if f.ndim != 3 or f.shape[0] < 1 or f.shape[2] != len(entry.channels) or not np.all(np.isfinite(f)):
        raise RmdbError(f"{path}: frames {f.shape} do not match {len(entry.channels)} channels, or hold NaN")
    if not 0 <= entry.key_frame < f.shape[1] or entry.params.shape[0] != f.shape[0]:
        raise RmdbError(f"{path}: key_frame or params do not match the {f.shape[0]} examples")
    return entry


def load_database(directory: str | Path) -> dict[str, GestureEntry]:
    directory = Path(directory)
    if not directory.is_dir():
        raise RmdbError(f"{directory}: no motion database here")
    return {p.stem: load_entry(p) for p in sorted(directory.glob("*.npz"))}


def write_provenance(directory: str | Path, provenance: dict) -> None:
    atomic_write_text(Path(directory) / "provenance.yaml", yaml.safe_dump(provenance, sort_keys=True))


def info(directory: str | Path) -> dict:
    db = load_database(directory)
    prov_path = Path(directory) / "provenance.yaml"
    prov = yaml.safe_load(prov_path.read_text()) if prov_path.exists() else {}
    out = {}
    for name, e in db.items():
        ranges = {p: [float(e.params[:, k].min()), float(e.params[:, k].max())]
                  for k, p in enumerate(e.param_names)} if e.params.size else {}
        out[name] = {"examples": e.n_examples, "frames": int(e.frames.shape[1]), "channels": len(e.channels),
                     "key_frame": e.key_frame, "parameters": ranges, "origin": e.origin,
                     "source": (prov.get("gestures", {}).get(name, {}) or {}).get("source", "")}
    return out
