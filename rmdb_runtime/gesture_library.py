"""The gesture library the daemon and CLI talk to: list gestures, describe their parameters,
synthesise a trajectory for given parameters.

Today it serves the authored keyframe gestures under `database/gestures/`; the motion
database (thesis 3.4) will plug in behind the same three calls, so the CLI does not change.
"""

from __future__ import annotations

import logging
from pathlib import Path

from .errors import GestureError
from .motion.keyframes import KeyframeGesture, load_keyframe_gesture
from .motion.trajectory import Trajectory

log = logging.getLogger("rmdb.gestures")


class GestureLibrary:
    def __init__(self, robot, directory: str | Path, rate_hz: float):
        self.robot = robot
        self.directory = Path(directory)
        self.rate_hz = rate_hz
        self.gestures: dict[str, KeyframeGesture] = {}
        self.rejected: dict[str, str] = {}
        self.reload()

    def reload(self) -> None:
        """(Re)load every gesture file; a bad file is logged and skipped, never fatal."""
        gestures, rejected = {}, {}
        if not self.directory.is_dir():
            raise GestureError(f"{self.directory}: gesture directory does not exist")
        for path in sorted(self.directory.glob("*.yaml")):
            try:
                g = load_keyframe_gesture(path, self.robot)
            except GestureError as exc:
                rejected[path.name] = str(exc)
                log.error("skipping gesture: %s", exc)
                continue
            gestures[g.name] = g
        self.gestures, self.rejected = gestures, rejected

    def names(self) -> list[str]:
        return sorted(self.gestures)

    def info(self, name: str) -> dict:
        g = self._get(name)
        return {"name": g.name, "description": g.description, "layer": g.layer,
                "source": g.source, "channels": g.channels,
                "parameters": {k: p.as_dict() for k, p in g.parameters.items()}}

    def synthesize(self, name: str, params: dict | None = None) -> Trajectory:
        return self._get(name).render(self.robot, self.rate_hz, params)

    def layer_of(self, name: str) -> str:
        return self._get(name).layer

    def _get(self, name: str) -> KeyframeGesture:
        try:
            return self.gestures[name.upper()]
        except KeyError:
            raise GestureError(f"unknown gesture {name!r}; known: {', '.join(self.names())}") from None
