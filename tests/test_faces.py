"""Speaker detection on real photos and painted frames; the camera component's failures."""

import asyncio

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from rmdb_runtime.config import CameraConfig, load_config  # noqa: E402
from rmdb_runtime.sensors.camera import CameraWatcher  # noqa: E402
from rmdb_runtime.sensors.faces import SpeakerDetector  # noqa: E402

from conftest import rmdb, write_config  # noqa: E402

YELLOW_BGR = (0, 230, 255)
BLUE_BGR = (230, 60, 0)


SHIPPED = CameraConfig()       # the shipped detector settings


def _scene(photo, n_people=1, size=300, tape=None):
    """A 640x480 frame with n copies of the photo side by side; tape=(person index, colour)."""
    face = cv2.resize(cv2.imread(str(photo)), (size, size))
    frame = np.full((480, 320 * max(2, n_people), 3), 90, np.uint8)
    for k in range(n_people):
        frame[20:20 + size, 320 * k + 10:320 * k + 10 + size] = face
    if tape is not None:
        k, colour = tape
        x = 320 * k + 10 + int(0.30 * size)
        cv2.rectangle(frame, (x, 20 + int(0.45 * size)), (x + 40, 20 + int(0.55 * size)), colour, -1)
    return frame


@pytest.mark.data
def test_the_astronaut_has_one_face_and_the_other_photos_none(shared_data):
    det = SpeakerDetector(CameraConfig())
    astro = det.detect(cv2.imread(str(shared_data / "faces" / "astronaut.png")), 0.0)
    assert len(astro.people) == 1
    x, y, z = astro.people[0].position_m
    assert 0.5 < z < 3.0 and abs(x) < 1.0            # in front of the robot, within reach of a talk
    for name in ("camera", "coffee", "chelsea"):
        assert SpeakerDetector(CameraConfig()).detect(cv2.imread(str(shared_data / "faces" / f"{name}.png")), 0.0).people == []


@pytest.mark.data
def test_the_speaker_is_the_face_nearest_a_painted_microphone(shared_data):
    photo = shared_data / "faces" / "astronaut.png"
    det = SpeakerDetector(SHIPPED)
    none = det.detect(_scene(photo, 2), 0.0)
    assert len(none.people) == 2 and none.speaker is None
    left_id, right_id = sorted(none.people, key=lambda p: p.face.x)[0].id, sorted(none.people, key=lambda p: p.face.x)[1].id
    right = det.detect(_scene(photo, 2, tape=(1, YELLOW_BGR)), 0.1)
    assert right.speaker == right_id
    left = det.detect(_scene(photo, 2, tape=(0, BLUE_BGR)), 0.2)
    assert left.speaker == left_id                   # the speaker changes with the microphone
    assert {p.id for p in left.people} == {left_id, right_id}   # ids are stable across frames
    # people further right in the image sit to the robot's right (-x)
    pos = {p.id: p.position_m for p in left.people}
    assert pos[right_id][0] < pos[left_id][0]


@pytest.mark.data
def test_a_new_face_gets_a_new_id_and_a_vanished_one_is_forgotten(shared_data):
    photo = shared_data / "faces" / "astronaut.png"
    det = SpeakerDetector(SHIPPED)
    one = det.detect(_scene(photo, 1), 0.0)
    two = det.detect(_scene(photo, 2), 0.1)
    (first,) = [p.id for p in one.people]
    assert first in {p.id for p in two.people} and len({p.id for p in two.people}) == 2
    empty = np.full((480, 640, 3), 90, np.uint8)
    det.detect(empty, 0.2)
    det.detect(empty, 2.0)                           # unseen for more than a second
    again = det.detect(_scene(photo, 1), 2.1)
    assert again.people[0].id not in {p.id for p in two.people}


def test_tape_of_an_unconfigured_colour_or_too_small_is_ignored():
    det = SpeakerDetector(CameraConfig())
    frame = np.full((480, 640, 3), 90, np.uint8)
    cv2.rectangle(frame, (100, 100), (140, 140), (0, 0, 255), -1)       # red: not a microphone colour
    cv2.rectangle(frame, (300, 100), (305, 104), YELLOW_BGR, -1)       # yellow, but a speck
    assert det.tapes(frame) == []
    cv2.rectangle(frame, (400, 300), (440, 340), YELLOW_BGR, -1)
    (tape,) = det.tapes(frame)
    assert tape.colour == "yellow" and abs(tape.cx - 420) < 2 and abs(tape.cy - 320) < 2


def test_a_camera_that_cannot_open_is_reported_and_retried():
    cfg = CameraConfig(source="/nonexistent/camera.avi", retry_s=0.1)
    watcher = CameraWatcher(cfg, lambda det: None)

    async def main():
        task = asyncio.create_task(watcher.run())
        for _ in range(300):
            await asyncio.sleep(0.05)
            if watcher.failures >= 2:
                break
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)

    asyncio.run(main())
    assert watcher.failures >= 2 and "cannot open" in watcher.last_error


@pytest.mark.data
def test_the_daemon_sees_people_arrive_from_a_video_and_keeps_ticking(shared_data, tmp_path):
    from rmdb_runtime.daemon.app import Runtime

    video = tmp_path / "people.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    frame = _scene(shared_data / "faces" / "astronaut.png", 2, size=300, tape=(0, YELLOW_BGR))
    for _ in range(45):
        writer.write(frame)
    writer.release()
    cfg = write_config(tmp_path, **{"camera.backend": "opencv", "camera.source": str(video),
                                    "executor.planner": "inline"})

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        for _ in range(400):
            await asyncio.sleep(0.05)
            if rt.camera is not None and rt.camera.frames >= 10:
                break
        people, speaker, ticks = dict(rt.people), rt.current_speaker, rt.executor.stats.n
        assert rt.last_event_s > 0
        stored = await rt.kv.get_json("people")
        rt.shutdown()
        assert await asyncio.wait_for(task, 60) == 0
        return people, speaker, ticks, stored

    people, speaker, ticks, stored = asyncio.run(main())
    assert len(people) == 2 and speaker in people
    assert {p["id"] for p in stored} == set(people)
    assert ticks > 0


@pytest.mark.data
def test_cli_sense_faces_reports_people_and_speaker(shared_data, tmp_path):
    r = rmdb("sense", "faces", str(shared_data / "faces" / "astronaut.png"), "--json", "-")
    assert r.returncode == 0, r.stderr
    import json

    out = json.loads(r.stdout)
    assert len(out["people"]) == 1 and out["frame_px"] == [512, 512]
    bad = rmdb("sense", "faces", str(tmp_path / "none.png"))
    assert bad.returncode == 1 and "none.png" in bad.stderr


@pytest.mark.data
def test_a_camera_that_dies_mid_run_is_reported_and_comes_back(shared_data, tmp_path):
    video = tmp_path / "loop.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    frame = _scene(shared_data / "faces" / "astronaut.png", 1, size=320)
    for _ in range(30):
        writer.write(frame)
    writer.release()
    frames = []
    watcher = CameraWatcher(CameraConfig(source=str(video), retry_s=0.2), frames.append, loop_files=True)

    async def main():
        task = asyncio.create_task(watcher.run())
        while len(frames) < 5:
            await asyncio.sleep(0.05)
        watcher._proc.kill()                          # the camera process dies
        while watcher.failures == 0:
            await asyncio.sleep(0.05)
        n = len(frames)
        for _ in range(200):
            await asyncio.sleep(0.05)
            if len(frames) > n + 5:
                break
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        return n

    n = asyncio.run(main())
    assert watcher.failures >= 1 and "died" in watcher.last_error
    assert len(frames) > n + 5                       # reopened and delivering again
    assert frames[-1].people
