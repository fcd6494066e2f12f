import time

import numpy as np
import pytest
import serial

from rmdb_runtime.drivers import DEFAULT_CHANNEL_MAP, make_driver
from rmdb_runtime.drivers.calibration import load_channel_map

from conftest import random_poses, reachable_poses


def crc16_ccitt_false(data: bytes) -> int:
    """Bitwise reference CRC, written independently of the driver's binascii.crc_hqx."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def read_frames(port, n, timeout_s=3.0):
    """Independent reader of the documented frame: A5 5A type seq len payload crc16-be."""
    buf = bytearray()
    frames = []
    deadline = time.monotonic() + timeout_s
    while len(frames) < n and time.monotonic() < deadline:
        buf += port.read(4096)
        while len(buf) >= 5:
            i = buf.find(b"\xa5\x5a")
            if i < 0:
                buf.clear()
                break
            del buf[:i]
            if len(buf) < 5 or len(buf) < 5 + buf[4] + 2:
                break
            length = buf[4]
            body, crc = bytes(buf[2:5 + length]), int.from_bytes(buf[5 + length:7 + length], "big")
            assert crc == crc16_ccitt_false(body), "CRC mismatch"
            frames.append((body[0], body[1], body[3:]))
            del buf[:7 + length]
    return frames


def test_loop_url_round_trip(robot):
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    d = make_driver("serial", robot, {"url": "loop://"})
    d.open()
    qs = reachable_poses(robot, 5, seed=4)
    for q in qs:
        assert d.write(q)
    frames = read_frames(d.port, 5)
    assert [f[1] for f in frames] == [0, 1, 2, 3, 4]
    for (ftype, _, payload), q in zip(frames, qs):
        assert ftype == 0x01 and len(payload) == 42
        assert np.all(np.abs(cmap.from_raw(np.frombuffer(payload, np.uint8)) - q) <= cmap.resolution / 2 + 1e-9)
    d.close()


def test_socat_pty_pair_frames_carry_crc_and_values(robot, socat_pair):
    a, b, _, _ = socat_pair
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    far = serial.Serial(str(b), timeout=0.1)
    d = make_driver("serial", robot, {"url": str(a)})
    d.open()
    up = robot.upper
    # out of limits at frame 3 (at the limit before it): must arrive clamped to the limit
    qs = np.vstack([up, up, up, up + 1.0, reachable_poses(robot, 26, seed=6, start=up)])
    for q in qs:
        assert d.write(q)
    frames = read_frames(far, 30)
    assert len(frames) == 30
    for k, (ftype, seq, payload) in enumerate(frames):
        assert ftype == 0x01 and seq == k
        values = cmap.from_raw(np.frombuffer(payload, np.uint8))
        assert np.all(values >= robot.lower - 1e-9) and np.all(values <= robot.upper + 1e-9)
        expect = np.clip(qs[k], robot.lower, robot.upper)
        assert np.all(np.abs(values - expect) <= cmap.resolution / 2 + 1e-9)
    d.safe_stop(robot.neutral)
    frames = read_frames(far, 2)
    assert [f[0] for f in frames] == [0x01, 0x02]
    d.close()
    far.close()


def test_port_vanishing_mid_stream_is_reported_and_recovered(robot, socat_pair):
    a, b, restart, kill = socat_pair
    d = make_driver("serial", robot, {"url": str(a), "reconnect_initial_s": 0.05, "reconnect_max_s": 0.2})
    d.open()
    far = serial.Serial(str(b), timeout=0.1)
    assert d.write(robot.neutral)
    far.close()
    kill()  # the USB adapter is pulled: both pty ends vanish
    results = [d.write(robot.neutral) for _ in range(3)]
    h = d.health()
    assert results[0] is False and h.state == "fault" and h.frames_dropped >= 1
    assert h.last_error
    restart()
    far = serial.Serial(str(b), timeout=0.1)
    deadline = time.monotonic() + 3
    while not d.write(robot.neutral):
        assert time.monotonic() < deadline, d.health()
        time.sleep(0.02)
    h = d.health()
    assert h.state == "ok" and h.reconnects >= 1
    assert read_frames(far, 1)[0][0] == 0x01
    d.close()
    far.close()


def test_feedback_frames_become_measured_state(robot):
    from rmdb_runtime.drivers.serial_port import encode_frame

    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    d = make_driver("serial", robot, {"url": "loop://"})
    d.open()
    q = random_poses(robot, 1, seed=8)[0]
    # loop:// echoes what is written: inject a controller feedback frame plus garbage
    d.port.write(b"\x00garbage\xa5" + encode_frame(b"\xa5\x5a", 0x81, 7, cmap.to_raw(q).tobytes()))
    got = d.read()
    assert got is not None and np.all(np.abs(got - q) <= cmap.resolution / 2 + 1e-9)
    d.close()


def test_unopenable_port_raises_a_clear_error(robot):
    from rmdb_runtime.errors import DriverError

    d = make_driver("serial", robot, {"url": "/dev/does-not-exist-rmdb"})
    with pytest.raises(DriverError, match="serial driver: cannot open"):
        d.open()
