"""Speaker detection (thesis 5.3.4): faces by Haar cascade, the microphones' coloured tape by
colour extraction, the speaker as the face nearest a microphone, positions in the robot
frame from a pinhole camera, and stable ids across frames.

Pure OpenCV/numpy, no asyncio: `camera.py` runs it in a thread. OpenCV releases the GIL in
its kernels, so detection does not stall the executor's ticks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import RmdbError

FACE_CASCADE = "haarcascade_frontalface_default.xml"
TRACK_FORGET_S = 1.0        # a person unseen for this long has left
SPEAKER_REACH_FACES = 3.0   # a microphone further than this many face widths speaks for nobody


class CameraError(RmdbError):
    """The camera cannot be opened or stopped delivering frames."""


@dataclass(frozen=True)
class Face:
    x: int
    y: int
    w: int
    h: int

    @property
    def centre(self) -> tuple[float, float]:
        return self.x + 0.5 * self.w, self.y + 0.5 * self.h


@dataclass(frozen=True)
class Tape:
    colour: str
    cx: float
    cy: float
    area_px: int


@dataclass
class Track:
    id: str
    position_m: np.ndarray
    face: Face
    last_seen_s: float


@dataclass
class Detection:
    faces: list[Face]
    tapes: list[Tape]
    people: list[Track]                 # tracked people in view, stable ids
    speaker: str | None                 # id of the person at a microphone
    t_s: float = 0.0
    timings_ms: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"people": [{"id": p.id, "position_m": [round(float(c), 3) for c in p.position_m],
                            "face_px": [p.face.x, p.face.y, p.face.w, p.face.h]} for p in self.people],
                "speaker": self.speaker,
                "tapes": [{"colour": t.colour, "centre_px": [round(t.cx, 1), round(t.cy, 1)], "area_px": t.area_px}
                          for t in self.tapes],
                "timings_ms": {k: round(v, 2) for k, v in self.timings_ms.items()}}


def _rotation(yaw_rad: float, pitch_rad: float) -> np.ndarray:
    """Camera axes -> robot axes: pitch (positive looks down) about x, then yaw about y."""
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    pitch = np.array([[1, 0, 0], [0, cp, sp], [0, -sp, cp]])
    yaw = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return yaw @ pitch


class SpeakerDetector:
    def __init__(self, cfg):
        from ..extras import require

        cv2 = require("cv2", "speaker detection")

        self.cv2 = cv2
        # one OpenCV worker thread: its kernels release the GIL, and a second pool thread
        # would take the core the executor's loop ticks on
        cv2.setNumThreads(1)
        self.cfg = cfg
        path = cv2.data.haarcascades + FACE_CASCADE
        self.cascade = cv2.CascadeClassifier(path)
        if self.cascade.empty():
            raise CameraError(f"cannot load the face cascade {path} (opencv-python-headless < 5 ships it)")
        self._clahe = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8))
        self.rot = _rotation(cfg.yaw_rad, cfg.pitch_rad)
        self.position_m = np.asarray(cfg.position_m, dtype=np.float64)
        self.tracks: dict[str, Track] = {}
        self._next_id = 1

    # ---- one frame -----------------------------------------------------------------------
    def _downscaled(self, frame_bgr: np.ndarray) -> tuple[np.ndarray, float]:
        """The frame at `detect_width_px` (never enlarged), and the scale applied."""
        h, w = frame_bgr.shape[:2]
        scale = min(1.0, self.cfg.detect_width_px / w)
        if scale >= 1.0:
            return frame_bgr, 1.0
        return self.cv2.resize(frame_bgr, (int(w * scale), int(h * scale)), interpolation=self.cv2.INTER_AREA), scale

    def faces(self, frame_bgr: np.ndarray) -> list[Face]:
        return self._faces(*self._downscaled(frame_bgr))

    def tapes(self, frame_bgr: np.ndarray) -> list[Tape]:
        return self._tapes(*self._downscaled(frame_bgr))

    def _faces(self, small: np.ndarray, scale: float) -> list[Face]:
        cv2 = self.cv2
        gray = cv2.cvtColor(small, cv2.COLOR_BGR2GRAY)
        if self.cfg.equalize == "global":
            gray = cv2.equalizeHist(gray)
        elif self.cfg.equalize == "clahe":
            gray = self._clahe.apply(gray)
        min_px = max(8, int(self.cfg.min_face_px * scale))
        found = self.cascade.detectMultiScale(gray, scaleFactor=self.cfg.scale_factor,
                                              minNeighbors=self.cfg.min_neighbors, minSize=(min_px, min_px))
        return [Face(int(x / scale), int(y / scale), int(fw / scale), int(fh / scale)) for x, y, fw, fh in found]

    def _tapes(self, small: np.ndarray, scale: float) -> list[Tape]:
        cv2 = self.cv2
        hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
        kernel = np.ones((3, 3), np.uint8)
        out = []
        min_area = self.cfg.min_tape_px * scale * scale
        for colour, r in self.cfg.tape_hsv.items():
            mask = cv2.inRange(hsv, np.array(r[:3], np.uint8), np.array(r[3:], np.uint8))
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
            n, _labels, stats, centroids = cv2.connectedComponentsWithStats(mask)
            for k in range(1, n):
                area = stats[k, cv2.CC_STAT_AREA]
                if area >= min_area:
                    out.append(Tape(colour, float(centroids[k, 0] / scale), float(centroids[k, 1] / scale),
                                    int(area / (scale * scale))))
        return out

    def position(self, face: Face, frame_w: int, frame_h: int) -> np.ndarray:
        """Robot-frame position of a face: distance from its width (pinhole), then the camera's
        pose. Camera axes: x right, y down, z forward; robot: x left, y up, z forward."""
        f = self.cfg.focal_px
        z = f * self.cfg.face_width_m / max(face.w, 1)
        u, v = face.centre
        cam = np.array([-(u - 0.5 * frame_w) * z / f, -(v - 0.5 * frame_h) * z / f, z])
        return self.position_m + self.rot @ cam

    def detect(self, frame_bgr: np.ndarray, t_s: float) -> Detection:
        import time

        t0 = time.perf_counter()
        small, scale = self._downscaled(frame_bgr)     # once for both detectors
        faces = self._faces(small, scale)
        t1 = time.perf_counter()
        tapes = self._tapes(small, scale)
        t2 = time.perf_counter()
        h, w = frame_bgr.shape[:2]
        people = self._track(faces, [self.position(f, w, h) for f in faces], t_s)
        speaker = self._speaker(people, tapes)
        return Detection(faces, tapes, people, speaker, t_s,
                         {"faces": 1e3 * (t1 - t0), "tape": 1e3 * (t2 - t1), "total": 1e3 * (time.perf_counter() - t0)})

    # ---- across frames -------------------------------------------------------------------
    def _track(self, faces: list[Face], positions: list[np.ndarray], t_s: float) -> list[Track]:
        """Greedy nearest-neighbour association within `track_max_jump_m`; new faces get new ids,
        tracks unseen for TRACK_FORGET_S are dropped."""
        free = dict(self.tracks)
        seen = []
        pairs = sorted(((float(np.linalg.norm(p - t.position_m)), k, tid)
                        for k, p in enumerate(positions) for tid, t in free.items()))
        taken_faces = set()
        for dist, k, tid in pairs:
            if dist > self.cfg.track_max_jump_m or k in taken_faces or tid not in free:
                continue
            t = free.pop(tid)
            t.position_m, t.face, t.last_seen_s = positions[k], faces[k], t_s
            taken_faces.add(k)
            seen.append(t)
        for k, (f, p) in enumerate(zip(faces, positions)):
            if k not in taken_faces:
                t = Track(f"person{self._next_id}", p, f, t_s)
                self._next_id += 1
                self.tracks[t.id] = t
                seen.append(t)
        for tid, t in list(self.tracks.items()):
            if t_s - t.last_seen_s > TRACK_FORGET_S:
                del self.tracks[tid]
        return sorted(seen, key=lambda t: t.id)

    @staticmethod
    def _speaker(people: list[Track], tapes: list[Tape]) -> str | None:
        """The face nearest a microphone (in the image, in face widths)."""
        best, best_d = None, SPEAKER_REACH_FACES
        for tape in tapes:
            for p in people:
                cx, cy = p.face.centre
                d = float(np.hypot(tape.cx - cx, tape.cy - cy)) / max(p.face.w, 1)
                if d < best_d:
                    best, best_d = p.id, d
        return best
