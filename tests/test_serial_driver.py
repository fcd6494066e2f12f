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


def test_while_retrying_promptly_a_port_back_late_in_a_long_outage_is_found_at_once(robot, socat_pair):
    """Shipped backoff (0.1 s doubling to 5 s) on a virtual clock: after 3 s down the retries
    are 1.6 s apart; `retry_promptly` (the shutdown ease waiting) brings them to 0.1 s, so a
    port back at 3.5 s carries the next frame within 0.1 s, and off again it backs off."""
    import asyncio

    from rmdb_runtime.clock import VirtualClock

    a, b, restart, kill = socat_pair
    clock = VirtualClock()
    d = make_driver("serial", robot, {"url": str(a)}, clock=clock)
    d.open()
    assert d.write(robot.neutral)
    kill()
    step_s = 1 / 30

    def run_for(seconds: float) -> list[bool]:
        sent = []
        for _ in range(round(seconds / step_s)):
            asyncio.run(clock.advance(step_s))
            sent.append(d.write(robot.neutral))
        return sent

    assert not any(run_for(0.5))                 # backing off: 0.1, 0.2, 0.4 s ...
    d.retry_promptly(True)
    attempts_before = d.health().errors
    assert not any(run_for(3.0))
    prompt_attempts = d.health().errors - attempts_before
    assert prompt_attempts >= 20, prompt_attempts    # a failed open every ~0.1 s (4 ticks)
    restart()
    assert any(run_for(0.15)) and d.state == "ok"
    d.retry_promptly(False)
    kill()
    before_kill = d.health().errors
    assert not any(run_for(1.0))
    assert d.health().errors - before_kill <= 4      # the fault, then 0.1, 0.2, 0.4 s apart
    d.close()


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


def decode_stream(data: bytes):
    """Independent tolerant decoder: (seq, raw payload) of every setpoint frame whose CRC
    holds, resynchronising one byte on, as the documented format's parser does."""
    buf, frames, i = bytes(data), [], 0
    while True:
        i = buf.find(b"\xa5\x5a", i)
        if i < 0 or len(buf) < i + 5 or len(buf) < i + 7 + buf[i + 4]:
            return frames
        length = buf[i + 4]
        body = buf[i + 2:i + 5 + length]
        if int.from_bytes(buf[i + 5 + length:i + 7 + length], "big") == crc16_ccitt_false(body):
            if body[0] == 0x01:
                frames.append((body[1], body[3:]))
            i += 7 + length
        else:
            i += 1


def drain(port, quiet_s=0.3):
    data, last = bytearray(), time.monotonic()
    while time.monotonic() - last < quiet_s:
        chunk = port.read(65536)
        if chunk:
            data += chunk
            last = time.monotonic()
    return bytes(data)


def test_a_write_timing_out_on_a_full_link_costs_the_robot_no_step(robot, socat_pair):
    """The robot stops reading until the link is full and a write times out. pyserial raised
    its timeout after os.write had taken the whole frame, so the driver took a frame the
    robot got as lost: it reused its seq and measured the next step from the frame before
    (two steps at the robot). Whatever the write did, the robot must see one step at most
    and no seq twice (one may be missing: a frame cut by the timeout, which the filler
    keeps any parser from taking)."""
    a, b, _, _ = socat_pair
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    step = robot.velocity_limit / 30.0
    base = np.clip(robot.neutral, robot.lower + 2 * step, robot.upper - 2 * step)
    pair = [base, base + step]               # each one step from the other
    far = serial.Serial(str(b), timeout=0.05)  # the robot stops reading: the link fills up
    d = make_driver("serial", robot, {"url": str(a), "write_timeout_s": 0.02,
                                      "reconnect_initial_s": 0.01, "reconnect_max_s": 0.01})
    d.open()
    k = 0
    while d.write(pair[k % 2]):
        k += 1
        assert k < 20000, "the pty never filled up"
    tried, before = pair[k % 2], pair[(k - 1) % 2]
    data = drain(far)                        # the robot reads again
    away = 2 * before - tried                # one step from `before`, two from `tried`
    deadline = time.monotonic() + 3
    sent = 0
    while sent < 5:
        sent += d.write(away)
        assert time.monotonic() < deadline, d.health()
        time.sleep(0.005)
    data += drain(far)
    d.close()
    far.close()

    got = decode_stream(data)
    values = np.array([cmap.from_raw(np.frombuffer(p, np.uint8)) for _, p in got])
    ratios = (np.abs(np.diff(values, axis=0)) / (step + cmap.resolution)).max(axis=1)
    assert ratios.max() <= 1.0 + 1e-9, f"a step of {ratios.max():.2f} limits at frame {ratios.argmax() + 1}"
    seqs = np.array([s for s, _ in got])
    assert np.all((np.diff(seqs) & 0xFF) != 0), "a seq came twice: a frame sent was taken as lost"
    assert d.health().errors >= 1


def _frame_hiding_a_pseudo_frame_zeros_complete():
    """A setpoint frame whose payload holds a header (raw values can be 0xA5 0x5A) and a
    pseudo-frame that a run of zeros after a cut completes with a valid CRC: two payload
    bytes are searched so the pseudo body's CRC is 0x0000, the bytes the zeros give it."""
    from rmdb_runtime.drivers.serial_port import MAX_PAYLOAD_BYTES, encode_frame

    pseudo_len = 40
    payload = bytearray(range(1, 43))
    payload[20:25] = b"\xa5\x5a\x01\x07" + bytes([pseudo_len])
    cut = 5 + 40                                    # the real frame's bytes that got out
    pseudo_known = payload[22:40]                   # pseudo body bytes inside the cut
    zeros = bytes(3 + pseudo_len - len(pseudo_known))
    for x in range(256):
        for y in range(256):
            pseudo_known[-2], pseudo_known[-1] = x, y
            if crc16_ccitt_false(bytes(pseudo_known) + zeros) == 0:
                payload[38], payload[39] = x, y
                return encode_frame(b"\xa5\x5a", 0x01, 9, bytes(payload)), cut, MAX_PAYLOAD_BYTES
    raise AssertionError("no such pair")


def test_resync_filler_never_lets_a_cut_frame_become_a_frame(robot):
    from rmdb_runtime.drivers.serial_port import FrameParser, encode_frame, resync_filler

    frame, cut, max_payload = _frame_hiding_a_pseudo_frame_zeros_complete()
    zeros = bytes(2 + 3 + max_payload + 2)
    assert FrameParser(b"\xa5\x5a").feed(frame[:cut] + zeros), "the crafted cut is not a trap for zeros"
    filler = resync_filler(b"\xa5\x5a", frame)
    assert len(set(filler)) == 1 and filler[0] not in (0x00, 0xA5)
    following = encode_frame(b"\xa5\x5a", 0x01, 10, bytes(42))
    for n in range(len(frame) + 1):              # every cut, the filler cut and sent again too
        for stream in (frame[:n] + filler, frame[:n] + filler[:n] + filler):
            got = [seq for _, seq, _ in FrameParser(b"\xa5\x5a").feed(stream + following)]
            assert got == ([9, 10] if n == len(frame) else [10]), (n, got)


def test_frames_lost_in_flight_when_the_link_dies_cost_the_robot_no_step(robot, socat_pair):
    """The robot read a ramp up to frame k-2; k-1 and k were still in the link when it died.
    The robot holds k-2, so the first frame after reconnection must be one step from it, not
    the two from the frame the driver sent last (in_flight_frames covers them)."""
    a, b, restart, kill = socat_pair
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    step = robot.velocity_limit / 30.0
    stride = np.minimum(step, (robot.upper - robot.lower) / 12)  # full speed where the range allows
    ramp = [robot.lower + (i + 1) * stride for i in range(10)]
    far = serial.Serial(str(b), timeout=0.05)
    d = make_driver("serial", robot, {"url": str(a), "reconnect_initial_s": 0.02,
                                      "reconnect_max_s": 0.05, "in_flight_frames": 3})
    d.open()
    for q in ramp[:-2]:
        assert d.write(q)
    held = decode_stream(drain(far, 0.2))[-1]      # what the robot holds: ramp[-3]
    for q in ramp[-2:]:
        assert d.write(q)                          # in the link, never read
    far.close()
    kill()                                         # the adapter is pulled with them inside
    assert not d.write(ramp[-1])
    restart()
    far = serial.Serial(str(b), timeout=0.05)
    deadline = time.monotonic() + 3
    sent = 0
    while sent < 3:                                # the executor holds at the last frame sent
        sent += d.write(d.last_sent())
        assert time.monotonic() < deadline, d.health()
        time.sleep(0.01)
    after = decode_stream(drain(far, 0.2))
    d.close()
    far.close()

    values = np.array([cmap.from_raw(np.frombuffer(p, np.uint8)) for _, p in [held] + after])
    assert np.allclose(values[0], ramp[-3], atol=cmap.resolution.max())
    ratios = (np.abs(np.diff(values, axis=0)) / (step + cmap.resolution)).max(axis=1)
    assert ratios.max() <= 1.0 + 1e-9, f"steps of {np.round(ratios, 2)} limits after the outage"
