"""The gesture library the daemon and CLI talk to: list gestures, describe their parameters,
synthesise a trajectory for given parameters.

Every gesture is declared by its file under `database/gestures/` (name, layer, parameters,
and authored keyframes). With a motion database (thesis 3.4, `database/motion/`) a gesture
that has examples there is synthesised from them (`motion/db_gesture.py`); the others, and
every gesture when no database is configured, play their keyframes.
"""

from __future__ import annotations

import logging
from pathlib import Path


from ..errors import GestureError, RmdbError
from .store import load_entry
from .gesture import DatabaseGesture, SynthesisOptions
from ..motion.keyframes import KeyframeGesture, load_keyframe_gesture
from ..motion.trajectory import Trajectory

log = logging.getLogger("rmdb.gestures")


class GestureLibrary:
    def __init__(self, robot, directory: str | Path, rate_hz: float, database: str | Path | None = None,
                 options: SynthesisOptions = SynthesisOptions(), checker=None):
        self.robot = robot
        self.checker = checker   # with one, no self-colliding database synthesis is handed out
        self.fallbacks = 0       # database syntheses replaced by keyframes for self-collision
        self.directory = Path(directory)
        self.database = Path(database) if database is not None else None
        self.options = options
        self.rate_hz = rate_hz
        self.gestures: dict[str, KeyframeGesture | DatabaseGesture] = {}
        self.keyframes: dict[str, KeyframeGesture] = {}
        self.rejected: dict[str, str] = {}
        self.reload()

    def reload(self) -> None:
        """(Re)load every gesture file and database entry; a bad one is logged, skipped and
        listed in `rejected` (file name -> reason), never fatal."""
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
        keyframes = dict(gestures)
        if self.database is not None:
            if not self.database.is_dir():
                raise GestureError(f"{self.database}: motion database directory does not exist")
            for name, spec in keyframes.items():
                path = self.database / f"{name}.npz"
                if not path.exists():
                    continue
                try:
                    entry = load_entry(path, self.robot)
                    gestures[name] = DatabaseGesture(spec, entry, self.robot, self.options)
                except Exception as exc:  # noqa: BLE001 - a broken entry never stops the daemon
                    why = str(exc) if isinstance(exc, RmdbError) else f"{path}: {type(exc).__name__}: {exc}"
                    rejected[path.name] = why
                    log.error("motion database entry skipped, %s plays its keyframes: %s", name, why)
        self.gestures, self.keyframes, self.rejected = gestures, keyframes, rejected

    def names(self) -> list[str]:
        return sorted(self.gestures)

    def info(self, name: str) -> dict:
        g = self._get(name)
        return {"name": g.name, "description": g.description, "layer": g.layer,
                "source": g.source, "channels": g.channels,
                "parameters": {k: p.as_dict() for k, p in g.parameters.items()}}

    def synthesize(self, name: str, params: dict | None = None) -> Trajectory:
        """A trajectory for the gesture and parameters. With a collision checker, a database
        synthesis that would self-collide (a blend corrected toward a target in the lap) is
        replaced by the gesture's keyframes, and when those collide too it is refused."""
        g = self._get(name)
        traj = g.render(self.robot, self.rate_hz, params)
        if self.checker is None or not isinstance(g, DatabaseGesture):
            return traj
        hit = self._collision(traj)
        if hit is None:
            return traj
        fallback = self.keyframes[g.name].render(self.robot, self.rate_hz, params)
        if self._collision(fallback) is None:
            self.fallbacks += 1
            log.warning("%s %s: database synthesis self-collides at frame %d (%s); playing the keyframes",
                        g.name, params or {}, *hit)
            return fallback
        raise GestureError(f"{g.name} {params or {}}: self-collides at frame {hit[0]} ({hit[1]}); not played")

    def warm_up(self) -> list[Trajectory]:
        """Synthesise every gesture once at its defaults, so each numba kernel a request can
        call (key-pose IK, collision checks) is compiled, or loaded from the on-disk cache,
        now and not inside the first request (a cold cache compiled POINT's IK in its first
        request: 11 s). The trajectories, in `names()` order; a gesture whose defaults are
        refused (GestureError: it self-collides) is logged and left out, never fatal."""
        trajs = []
        for name in self.names():
            try:
                trajs.append(self.synthesize(name))
            except GestureError as exc:
                log.warning("warm-up: %s", exc)
        return trajs

    def _collision(self, traj: Trajectory) -> tuple[int, str] | None:
        q = self.robot.full_frames(traj.channels, traj.positions)
        bad = self.checker.first_colliding(q)
        if bad < 0:
            return None
        contacts = self.checker.contacts(q[bad])
        return bad, ", ".join(f"{c.link_a}/{c.link_b}" for c in contacts) or "contact"

    def render_keyframes(self, name: str, params: dict | None = None) -> Trajectory:
        """The authored keyframe rendering, database or not (what the database is built from)."""
        self._get(name)
        return self.keyframes[name.upper()].render(self.robot, self.rate_hz, params)

    def layer_of(self, name: str) -> str:
        return self._get(name).layer

    def _get(self, name: str) -> KeyframeGesture | DatabaseGesture:
        try:
            return self.gestures[name.upper()]
        except KeyError:
            raise GestureError(f"unknown gesture {name!r}; known: {', '.join(self.names())}") from None


def library_from_config(cfg, robot, rate_hz: float | None = None, database: str | Path | None = None) -> GestureLibrary:
    """The library a configuration asks for: its gesture files, motion database (or
    `database` instead) and options, checking every database synthesis for self-collision."""
    from ..robot.collision import SelfCollisionChecker

    checker = SelfCollisionChecker(robot)
    checker.warm_up()          # a request never pays for loading the checker's kernels
    return GestureLibrary(robot, cfg.gestures_directory, cfg.executor.rate_hz if rate_hz is None else rate_hz,
                          database or cfg.gestures_database,
                          SynthesisOptions(correction=None if cfg.gesture_correction is None
                                           else frozenset(cfg.gesture_correction)), checker)
