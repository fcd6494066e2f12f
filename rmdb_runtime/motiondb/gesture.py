"""A gesture synthesised from the motion database (thesis 3.4.3, eq. 3.10), behind the same
interface as an authored keyframe gesture (name, layer, parameters, render).

For a request the gesture's examples are blended with Welsch weights over the parameters the
database measured (`synthesis.ExampleSet`):
  POINT, PUNCH   the hand's position at the key pose: the target itself when the examples
                 reach that far, else the point on the shoulder->target ray as far out as they
                 go (pointing at someone across the room); POINT's head follows the hand, or
                 a requested face direction (phi, theta), blended over where each example looked
  GAZE           (phi, theta);  SHAKE_BOTH  the hands' distance l
  authored       their variation knobs (amplitude, the target angles of FLEX_MUSCLE)
  no parameter   (BOW and the two-hand wave from captures) the medoid example, the one
                 nearest all the others once aligned: a real, crisp motion where the mean of
                 waves in slightly different phase would flatten them; scaled about its first
                 frame by `amplitude` (only the channels the file's `database.amplitude_channels`
                 names, when it names some: BOW's trunk and neck)
Then, beyond the thesis: one-hand gestures are mirrored onto the hand on the target's side (the
database stores them left-handed); gestures whose file declares `key_pose_correction` (POINT,
PUNCH) get the key-pose correction of `key_pose.py` (`gestures.correction` can choose others); `repeats` re-tiles the repeated cycle
(the keyframes' cycle for authored entries; for captured ones the waves `motion/cycles.py` finds in
the played example, and a captured gesture without any takes no `repeats`); `speed` resamples in
time, slowed further where a channel's velocity limit requires it; every frame is clipped to
the joint limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot.kinematics import marker
from ..errors import GestureError
from .store import GestureEntry
from ..motion.cycles import find_cycle_boundaries, retile
from ..motion.key_pose import correct_key_pose
from ..motion.keyframes import KeyframeGesture
from ..motion.mirror import mirror
from ..motion.retime import limit_speed
from ..motion.synthesis import ExampleSet
from ..motion.trajectory import Trajectory

HAND_TARGET = ("x", "y", "z")
HEAD_PREFIXES = ("neck_", "eye_")
VELOCITY_MARGIN = 0.95     # a too-fast step is slowed until every channel is under this share of its limit


@dataclass(frozen=True)
class SynthesisOptions:
    correction: frozenset | None = None   # gestures that get the key-pose IK; None: as their files declare
    c_steps2: float | None = None                            # Welsch c; None: synthesis default


class DatabaseGesture:
    def __init__(self, spec: KeyframeGesture, entry: GestureEntry, robot, options: SynthesisOptions):
        self.spec, self.entry, self.options = spec, entry, options
        self.name, self.description, self.layer = spec.name, spec.description, spec.layer
        self.path, self.parameters, self.one_hand = spec.path, spec.parameters, spec.one_hand
        self.channels = list(entry.channels)
        self.source = f"motion database: {entry.n_examples} examples ({entry.origin})"
        self._ch = robot.indices(entry.channels)
        names = list(entry.param_names)
        self._hand = all(p in names for p in HAND_TARGET)
        # what `amplitude` scales in a parameterless blend: BOW's file names the trunk and neck,
        # so a deeper or shallower bow keeps the captured arms' clearance of the thighs
        prefixes = spec.database.amplitude_channels
        self._amplitude_cols = [k for k, c in enumerate(entry.channels)
                                if prefixes is None or c.startswith(prefixes)]
        # the blend's parameters: measured ones, and variation knobs the request can set (speed
        # is applied by resampling, so examples differing only in speed are averaged)
        self._dims, self._keys = [], []
        for k, pname in enumerate(names):
            base = pname.removeprefix("variation_")
            if base in spec.parameters and base not in ("speed", "repeats", "side"):
                self._dims.append(k)
                self._keys.append(base)
        params = entry.params[:, self._dims] if self._dims else np.zeros((entry.n_examples, 0))
        lo = params.min(axis=0) if params.size else np.zeros(0)
        hi = params.max(axis=0) if params.size else np.zeros(0)
        self._set = ExampleSet(self.name, self._ch, entry.frames, entry.key_frame, params, tuple(self._keys),
                               lo, np.maximum(hi, lo + 1e-6), options.c_steps2)
        # POINT also measured where its face looks (face_phi, face_theta): an explicit phi/theta
        # request blends the head's channels over those instead of following the hand
        self._face = None
        if ({"face_phi", "face_theta"} <= set(names) and {"phi", "theta"} <= set(spec.parameters)
                and entry.origin != "captures"):
            cols = [k for k, c in enumerate(entry.channels) if c.startswith(("neck_", "eye_"))]
            fp = entry.params[:, [names.index("face_phi"), names.index("face_theta")]]
            if cols:
                self._face = (cols, ExampleSet(self.name, self._ch[cols], entry.frames[:, :, cols], entry.key_frame,
                                               fp, ("phi", "theta"), fp.min(axis=0),
                                               np.maximum(fp.max(axis=0), fp.min(axis=0) + 1e-6), options.c_steps2))
        # captured POINT: the retargeting follows the neck's pitch and roll, never where the face
        # turns, so a requested (phi, theta) takes the head from the gesture's own keyframes
        self._keyframe_head = None
        if self._face is None and {"phi", "theta"} <= set(spec.parameters):
            self._keyframe_head = [c for c in spec.channels if c.startswith(HEAD_PREFIXES)] or None
        flat = entry.frames.reshape(entry.n_examples, -1)
        d2 = ((flat[:, None, :] - flat[None, :, :]) ** 2).sum(axis=2)
        self._medoid = int(np.argmin(d2.sum(axis=1)))
        self._cycle_bounds = self._find_cycle() if "repeats" in spec.parameters else None
        if "repeats" in spec.parameters and self._cycle_bounds is None:
            # nothing to repeat: the parameter is not offered (resolve_params refuses it)
            self.parameters = {k: p for k, p in spec.parameters.items() if k != "repeats"}
        if self._hand:
            self._shoulder = marker(robot, robot.neutral[None], "shoulder_l")[0]
            hands = entry.params[:, [names.index(p) for p in HAND_TARGET]]
            self._reach_m = float(np.linalg.norm(hands - self._shoulder, axis=1).max())

    @property
    def corrected(self) -> bool:
        """Whether the key-pose IK follows the blend: configured, else the gesture file's say."""
        if self.options.correction is None:
            return self.spec.database.key_pose_correction
        return self.name in self.options.correction

    def _find_cycle(self) -> np.ndarray | None:
        """Frames at the same phase of each repeated cycle, b_0 < ... < b_n: the keyframes' own
        cycle for an authored entry, the waves found in the played (medoid) example of a
        captured one (the examples are aligned, so blends share them); None without any."""
        if self.entry.cycle is not None:
            start, period, stored = self.entry.cycle
            return start + period * (np.arange(stored + 1) - 1)
        if self.entry.origin != "captures":
            return None
        return find_cycle_boundaries(self.entry.frames[self._medoid], self.entry.rate_hz)

    def resolve_params(self, params):
        if "repeats" not in self.parameters and params and "repeats" in params:
            if params["repeats"] != 1:
                raise GestureError(f"{self.name}: the captured motion has no repeated cycle, so "
                                   f"repeats={params['repeats']!r} cannot be played (only 1)")
            params = {k: v for k, v in params.items() if k != "repeats"}
        given = self.spec.resolve_params(params)
        if "repeats" not in self.parameters:
            given.pop("repeats", None)
        return given

    def hand_target(self, target_l: np.ndarray) -> np.ndarray:
        """Where the (left) hand goes for a target in the left arm's frame of the room."""
        d = target_l - self._shoulder
        dist = float(np.linalg.norm(d))
        if dist <= self._reach_m:
            return target_l
        return self._shoulder + d * (self._reach_m / max(dist, 1e-9))

    def weights(self, given: dict) -> np.ndarray:
        """Eq. 3.10 weights for a resolved request (left-side coordinates)."""
        if not self._dims:
            w = np.zeros(self.entry.n_examples)
            w[self._medoid] = 1.0
            return w
        return self._set.weights(self._target(given))

    def _side(self, given: dict) -> float:
        side = given.get("side", 0.0)
        if side == 0.0:
            side = -1.0 if given.get("x", 0.0) < 0 else 1.0
        return side

    def _target(self, given: dict) -> np.ndarray:
        t = np.array([given[k] for k in self._keys], dtype=float)
        if self._hand:
            j = [self._keys.index(p) for p in HAND_TARGET]
            xyz = t[j].copy()
            if self._side(given) < 0:
                xyz[0] = -xyz[0]          # stored left-handed: a target on the right, mirrored
            t[j] = self.hand_target(xyz)
        return t

    def blend(self, robot, given: dict, face: bool = False) -> np.ndarray:
        """Eq. 3.10 for resolved parameters, then amplitude and the key-pose correction:
        (T, D) frames over the stored (left-handed) channels, in the examples' time base.
        `face`: the head follows the requested (phi, theta) rather than the hand."""
        e = self.entry
        frames = np.tensordot(self.weights(given), e.frames, axes=1)     # (T, D)
        if face and self._face is not None:
            cols, fset = self._face
            phi = given["phi"] * (-1.0 if self.one_hand and self._side(given) < 0 else 1.0)   # stored left
            frames[:, cols] = fset.synthesize(np.array([phi, given["theta"]]))
        if not self._dims and "amplitude" in given:
            a = given["amplitude"] / self.parameters["amplitude"].default
            cols = self._amplitude_cols
            frames[:, cols] = frames[0, cols] + a * (frames[:, cols] - frames[0, cols])
        if self._hand and self.corrected:
            hand = self._target(given)[[self._keys.index(p) for p in HAND_TARGET]]
            frames = correct_key_pose(robot, frames[None], self._ch, e.key_frame, hand[None])[0]
        return frames

    def render(self, robot, rate_hz: float, params: dict | None = None) -> Trajectory:
        given = self.resolve_params(params)
        e = self.entry
        frames = self.blend(robot, given, face=bool(params) and ("phi" in params or "theta" in params))
        key = e.key_frame
        ch = self._ch
        if self._keyframe_head and bool(params) and ("phi" in params or "theta" in params):
            ch, frames = self._head_from_keyframes(robot, given, ch, frames)
        if self.one_hand:
            side = self._side(given)
            given["side"] = side
            if side < 0:
                ch, frames = mirror(robot, ch, frames)
        frames, key = self._repeat(frames, key, int(given.get("repeats", 0)))
        frames = np.clip(frames, robot.lower[ch], robot.upper[ch])
        speed = given.get("speed", 1.0)
        # too-fast steps slowed where they are, not the whole gesture by its fastest step
        frames, key = limit_speed(frames, key, e.rate_hz * speed, robot.velocity_limit[ch], VELOCITY_MARGIN)
        traj = Trajectory(self.name, ch, frames, e.rate_hz * speed, given, (key,),
                          self.spec.hold_end, self.spec.approach_s)
        # the key pose on a sample of the played rate, not between two: a captured pointing arm
        # swings through it without the authored hold (a few cm a frame), so slow by < 1 frame
        at = key * rate_hz / traj.rate_hz
        if key > 0 and abs(at - round(at)) > 1e-6:
            traj = Trajectory(self.name, ch, frames, traj.rate_hz * at / np.ceil(at), given, (key,),
                              self.spec.hold_end, self.spec.approach_s)
        return traj.resampled(rate_hz)

    def _head_from_keyframes(self, robot, given: dict, ch: np.ndarray, frames: np.ndarray):
        """The keyframes' head channels for the requested face direction, on the stored (left)
        side, re-timed so their key pose meets the blend's: (channels, frames) with those
        channels replaced or added."""
        left = dict(given, side=1.0)
        if self.one_hand and self._side(given) < 0:
            left["phi"] = -given["phi"]               # stored left-handed: mirrored afterwards
        kf = self.spec.render(robot, self.entry.rate_hz, {k: v for k, v in left.items() if k in self.spec.parameters})
        names = [robot.channels[int(c)].name for c in kf.channels]
        k_kf, k_e = kf.key_frames[0] if kf.key_frames else 0, self.entry.key_frame
        t = np.arange(len(frames), dtype=float)
        t_kf = np.where(t <= k_e, t * k_kf / max(k_e, 1),
                        k_kf + (t - k_e) * (kf.n_frames - 1 - k_kf) / max(len(frames) - 1 - k_e, 1))
        out_ch, out = list(int(c) for c in ch), frames.copy()
        for name in self._keyframe_head:
            col = np.interp(t_kf, np.arange(kf.n_frames), kf.positions[:, names.index(name)])
            c = robot.index(name)
            if c in out_ch:
                out[:, out_ch.index(c)] = col
            else:
                out_ch.append(c)
                out = np.concatenate([out, col[:, None]], axis=1)
        return np.array(out_ch, dtype=np.int64), out

    def _repeat(self, frames: np.ndarray, key: int, repeats: int) -> tuple[np.ndarray, int]:
        """Play the repeated cycle `repeats` times instead of the examples' own count."""
        if self._cycle_bounds is None or repeats <= 0 or self._cycle_bounds[-1] >= len(frames):
            return frames, key
        return retile(frames, key, self._cycle_bounds, repeats)
