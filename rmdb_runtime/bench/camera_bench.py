"""`rmdb bench camera`: the speaker detector's frame rate on 640x480 video while the executor
ticks, and the executor's tick lateness with the camera thread running and paused, in one run
(alternating 1 s segments, so machine noise falls on both alike).

The camera runs as the daemon runs it (`sensors/camera.py`: a worker process). The video is
made from the shared astronaut photograph (one real face) drifting across a
640x480 frame, with a painted yellow microphone tape below the face, written as an MJPG AVI
and read back through OpenCV's VideoCapture as a camera file source would be.
"""

from __future__ import annotations

import asyncio
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from .executor_bench import interrupter, lateness_summary, bench_executor

SEGMENT_S = 1.0
FRAME_PX = (640, 480)


def make_video(photo: Path, out: Path, frames: int = 90) -> Path:
    import cv2

    img = cv2.imread(str(photo))
    if img is None:
        raise FileNotFoundError(f"{photo}: cannot read the photo the benchmark video is made from")
    face = cv2.resize(img, (400, 400))          # a 76 px face: someone about 1.2 m away
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, FRAME_PX)
    for k in range(frames):
        frame = np.full((FRAME_PX[1], FRAME_PX[0], 3), 90, np.uint8)
        x = int(20 + 200 * (0.5 + 0.5 * np.sin(2 * np.pi * k / frames)))
        frame[10:410, x:x + 400] = face
        cv2.rectangle(frame, (x + 150, 200), (x + 200, 240), (0, 230, 255), -1)   # the microphone's tape
        writer.write(frame)
    writer.release()
    return out


async def _measure(seconds: float, config_path, photo: Path) -> dict:
    cfg, clock, driver, ex, library = bench_executor(config_path)

    tmp = Path(tempfile.mkdtemp(prefix="rmdb-camera-"))
    video = make_video(photo, tmp / "astronaut.avi")
    cam_cfg = dataclasses.replace(cfg.camera, source=str(video))
    from ..sensors.camera import CameraWatcher

    on_flag = {"on": False}
    stats = {"frames": 0, "with_face": 0, "with_speaker": 0, "ms": []}

    def deliver(det):
        if not on_flag["on"]:
            return
        stats["frames"] += 1
        stats["ms"].append(det.timings_ms["total"])
        stats["with_face"] += bool(det.people)
        stats["with_speaker"] += det.speaker is not None

    # the daemon's own component: a worker process, detections over a pipe
    watcher = CameraWatcher(cam_cfg, deliver, loop_files=True)
    cam_task = None
    late = {True: [], False: []}
    missed = {True: 0, False: 0}
    on_time = 0.0
    elapsed, on = 0.0, False
    while elapsed < seconds:
        on = not on
        if on:
            cam_task = asyncio.create_task(watcher.run())
            while watcher.frames == 0:          # the worker is up and delivering
                await asyncio.sleep(0.05)
        on_flag["on"] = on
        n0, m0 = ex.stats.n, ex.stats.missed
        run = asyncio.create_task(ex.run())
        intr = asyncio.create_task(interrupter(ex, library, 0.5, clock))
        t0 = time.monotonic()
        await asyncio.sleep(SEGMENT_S)
        if on:
            on_time += time.monotonic() - t0
        intr.cancel()
        run.cancel()
        await asyncio.gather(run, intr, return_exceptions=True)
        on_flag["on"] = False
        if cam_task is not None:
            cam_task.cancel()
            await asyncio.gather(cam_task, return_exceptions=True)
            cam_task = None
            watcher.frames = 0
        w = ex.stats.lateness_s.size
        idx = np.arange(n0, ex.stats.n) % w
        late[on].extend(ex.stats.lateness_s[idx])
        missed[on] += ex.stats.missed - m0
        elapsed += SEGMENT_S
    driver.close()
    ex.close()
    with_cam, without = lateness_summary(late[True], missed[True]), lateness_summary(late[False], missed[False])
    ms = np.asarray(stats["ms"] or [np.nan])
    return {
        "seconds": seconds, "frame_px": list(FRAME_PX), "detect_width_px": cam_cfg.detect_width_px,
        "camera": {"frames": stats["frames"], "fps": stats["frames"] / max(on_time, 1e-9),
                   "frame_ms": {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99))},
                   "frames_with_a_face": stats["with_face"], "frames_with_the_speaker": stats["with_speaker"]},
        "executor_with_camera": with_cam, "executor_without_camera": without,
        "p99_ratio_with_over_without": with_cam["lateness_ms"]["p99"] / max(without["lateness_ms"]["p99"], 1e-6),
        "camera_fps_setting": cam_cfg.fps,
        "goals": {"camera_at_least_15_fps": stats["frames"] / max(on_time, 1e-9) >= 15.0},
    }


def run(seconds: float = 10.0, config_path=None, photo: str | None = None) -> dict:
    import os

    if photo is None:
        root = Path(os.environ.get("RMDB_SHARED_DATA", Path(__file__).resolve().parents[2].parent / "shared" / "data"))
        photo = root / "faces" / "astronaut.png"
    return asyncio.run(_measure(seconds, config_path, Path(photo)))
