"""The camera coroutine: frames from OpenCV's VideoCapture (a device or a file) are read and
analysed in a worker process; detections (a few hundred bytes) come back over a pipe.

A process, not a thread: the detector's Python glue between OpenCV calls would share the GIL
with the ticking loop (measured: executor p99 lateness 0.01 -> 1 ms with a thread), and a
process keeps that off the loop entirely. A camera that fails to open or stops delivering is
reported and reopened every `retry_s`; the daemon keeps running.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import threading
import time
from typing import Callable

import numpy as np

from .faces import CameraError, Detection, Face, Tape, Track

log = logging.getLogger("rmdb.camera")

MAX_FAILED_READS = 15     # consecutive empty reads before a device counts as dead
CAMERA_NICE = 19          # lowest scheduling priority: the daemon always wins a core


def open_capture(source: str, width_px: int, height_px: int):
    from ..extras import require

    cv2 = require("cv2", "the camera")

    src = int(source) if source.isdigit() else source
    cap = cv2.VideoCapture(src)
    if not cap.isOpened():
        raise CameraError(f"camera.source {source!r}: cannot open")
    if isinstance(src, int):
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, width_px)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height_px)
    return cap


def _worker(cfg, conn, parent_pid: int, max_fps: float, loop_files: bool) -> None:
    """Child process: read, pace, detect, send. Exits when told, or when the parent is gone."""
    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                os._exit(0)

    threading.Thread(target=watch, daemon=True).start()
    try:
        os.nice(CAMERA_NICE)        # the ticking loop wins whenever both want the same core
    except OSError:
        pass
    from .faces import SpeakerDetector

    try:
        cap = open_capture(cfg.source, cfg.width_px, cfg.height_px)
        detector = SpeakerDetector(cfg)
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which retries
        conn.send(("error", str(exc)))
        return
    conn.send(("ready", None))
    period = 1.0 / max_fps
    next_t = time.monotonic()
    failed = 0
    is_device = cfg.source.isdigit()
    try:
        while not conn.poll():
            ok, frame = cap.read()
            if not ok or frame is None:
                if not is_device:
                    if loop_files and cap.get(1) > 0:      # CAP_PROP_POS_FRAMES: rewind the file
                        cap.set(1, 0)
                        continue
                    conn.send(("end", None))
                    return
                failed += 1
                if failed >= MAX_FAILED_READS:
                    conn.send(("error", f"camera.source {cfg.source!r}: stopped delivering frames"))
                    return
                time.sleep(0.02)
                continue
            failed = 0
            t0 = time.perf_counter()
            det = detector.detect(frame, time.monotonic())
            conn.send(("det", _to_wire(det, time.perf_counter() - t0)))
            next_t += period                       # a device paces itself; a file is paced here
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()
    except (BrokenPipeError, EOFError):
        pass
    finally:
        cap.release()


def _to_wire(det: Detection, busy_s: float) -> dict:
    return {"t_s": det.t_s, "speaker": det.speaker, "busy_s": busy_s,
            "people": [(p.id, p.position_m.tolist(), (p.face.x, p.face.y, p.face.w, p.face.h)) for p in det.people],
            "tapes": [(t.colour, t.cx, t.cy, t.area_px) for t in det.tapes]}


def _from_wire(msg: dict) -> Detection:
    people = [Track(pid, np.asarray(pos), Face(*face), msg["t_s"]) for pid, pos, face in msg["people"]]
    return Detection([p.face for p in people], [Tape(*t) for t in msg["tapes"]], people, msg["speaker"],
                     msg["t_s"], {"total": 1e3 * msg["busy_s"]})


class CameraWatcher:
    def __init__(self, cfg, deliver: Callable[[Detection], None], loop_files: bool = False,
                 max_fps: float | None = None):
        self.cfg = cfg
        self.deliver = deliver            # called on the loop with each detection
        self.loop_files = loop_files      # rewind a video file at its end (demos, benchmarks)
        self.max_fps = max_fps or cfg.fps
        self.frames = 0
        self.busy_s = 0.0
        self.failures = 0
        self.last_error: str | None = None
        self._t0 = time.monotonic()

    def status(self) -> dict:
        return {"source": self.cfg.source, "frames": self.frames,
                "fps": self.frames / max(1e-9, time.monotonic() - self._t0),
                "failures": self.failures, "last_error": self.last_error}

    async def run(self) -> None:
        """Owned by the runtime: returns when a file ends, otherwise retries a failing camera."""
        while True:
            try:
                if await self._run_once():
                    log.info("camera source %s ended", self.cfg.source)
                    return
            except CameraError as exc:
                self.failures += 1
                self.last_error = str(exc)
                log.error("%s; retrying in %.1f s", exc, self.cfg.retry_s)
                await asyncio.sleep(self.cfg.retry_s)

    async def _run_once(self) -> bool:
        loop = asyncio.get_running_loop()
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(self.cfg, child, os.getpid(), self.max_fps, self.loop_files),
                           name="rmdb-camera", daemon=True)
        proc.start()
        self._proc = proc
        child.close()
        done = loop.create_future()

        def settle(result, exc=None):
            if not done.done():
                done.set_exception(exc) if exc else done.set_result(result)

        def on_detection(msg):
            self.frames += 1
            self.busy_s += msg["busy_s"]
            self.deliver(_from_wire(msg))

        def read():
            try:
                while True:
                    kind, payload = parent.recv()
                    if kind == "det":
                        loop.call_soon_threadsafe(on_detection, payload)
                    elif kind == "error":
                        loop.call_soon_threadsafe(settle, None, CameraError(payload))
                        return
                    elif kind == "end":
                        loop.call_soon_threadsafe(settle, True)
                        return
            except (EOFError, OSError):
                loop.call_soon_threadsafe(settle, None, CameraError("camera worker process died"))

        reader = threading.Thread(target=read, name="camera-reader", daemon=True)
        reader.start()
        try:
            return await done
        finally:
            try:
                parent.send("stop")
            except (BrokenPipeError, OSError):
                pass
            await asyncio.to_thread(proc.join, 2.0)
            if proc.is_alive():
                proc.terminate()
            parent.close()
