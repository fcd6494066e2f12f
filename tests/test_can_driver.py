import threading
import time

import can
import numpy as np
import pytest

from rmdb_runtime.drivers import make_driver
from rmdb_runtime.drivers.calibration import load_channel_map
from rmdb_runtime.drivers import DEFAULT_CHANNEL_MAP

from conftest import random_poses, reachable_poses


def _decode(robot, msgs, cmap):
    """Independent decoder of the documented layout: 0x100+k carry 8 values each, then SYNC."""
    assert [m.arbitration_id for m in msgs] == [0x100, 0x101, 0x102, 0x103, 0x104, 0x105, 0x080]
    assert [m.dlc for m in msgs] == [8, 8, 8, 8, 8, 2, 1]
    raw = np.frombuffer(b"".join(bytes(m.data) for m in msgs[:6]), dtype=np.uint8)
    return cmap.from_raw(raw), msgs[6].data[0]


@pytest.fixture
def channel(request):
    return f"rmdb-test-{request.node.name}"


def test_every_frame_decodes_to_the_commanded_values_at_30_hz(robot, channel):
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    peer = can.Bus(interface="virtual", channel=channel)
    d = make_driver("can", robot, {"interface": "virtual", "channel": channel})
    d.open()
    frames = reachable_poses(robot, 30, seed=2)
    received = []

    def listen():
        while len(received) < 30 * 7:
            m = peer.recv(timeout=2)
            if m is None:
                return
            received.append(m)

    t = threading.Thread(target=listen)
    t.start()
    t0 = time.monotonic()
    for k, f in enumerate(frames):
        time.sleep(max(0.0, t0 + k / 30 - time.monotonic()))
        assert d.write(f)
    t.join(5)
    d.close()
    peer.shutdown()
    assert len(received) == 30 * 7
    syncs = []
    for k in range(30):
        values, seq = _decode(robot, received[7 * k:7 * k + 7], cmap)
        assert seq == k
        assert np.all(np.abs(values - frames[k]) <= cmap.resolution / 2 + 1e-9)
        syncs.append(received[7 * k + 6].timestamp)
    rate = (len(syncs) - 1) / (syncs[-1] - syncs[0])
    assert 25 < rate < 35


def test_out_of_limit_frames_never_reach_the_bus(robot, channel):
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    peer = can.Bus(interface="virtual", channel=channel)
    d = make_driver("can", robot, {"interface": "virtual", "channel": channel})
    d.open()
    d.write(robot.upper + 5.0)
    msgs = [peer.recv(timeout=1) for _ in range(7)]
    values, _ = _decode(robot, msgs, cmap)
    assert np.all(values <= robot.upper + 1e-9) and np.all(values >= robot.lower - 1e-9)
    d.close()
    peer.shutdown()


def test_bus_shut_down_mid_stream_is_reported_and_reconnected(robot, channel):
    peer = can.Bus(interface="virtual", channel=channel)
    d = make_driver("can", robot, {"interface": "virtual", "channel": channel,
                                   "reconnect_initial_s": 0.05, "reconnect_max_s": 0.2})
    d.open()
    assert d.write(robot.neutral)
    d.bus.shutdown()  # the bus goes away under the driver
    assert not d.write(robot.neutral)
    h = d.health()
    assert h.state == "fault" and "closed bus" in h.last_error and h.frames_dropped == 1
    assert not d.write(robot.neutral)  # within the backoff: dropped, not retried
    time.sleep(0.06)
    while peer.recv(timeout=0) is not None:
        pass
    assert d.write(robot.neutral)  # retried after the backoff
    h = d.health()
    assert h.state == "ok" and h.reconnects == 1
    assert peer.recv(timeout=1).arbitration_id == 0x100
    d.close()
    peer.shutdown()


def test_safe_stop_sends_the_hold_frame(robot, channel):
    peer = can.Bus(interface="virtual", channel=channel)
    d = make_driver("can", robot, {"interface": "virtual", "channel": channel})
    d.open()
    d.safe_stop(robot.neutral)
    ids = [peer.recv(timeout=1).arbitration_id for _ in range(8)]
    assert ids[-1] == 0x081
    d.close()
    peer.shutdown()


def test_feedback_frames_are_read_as_measured_state(robot, channel):
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    peer = can.Bus(interface="virtual", channel=channel)
    d = make_driver("can", robot, {"interface": "virtual", "channel": channel})
    d.open()
    assert d.read() is None
    q = random_poses(robot, 1, seed=9)[0]
    raw = cmap.to_raw(q)
    for k in range(6):
        peer.send(can.Message(arbitration_id=0x180 + k, is_extended_id=False, data=bytes(raw[8 * k:8 * k + 8])))
    time.sleep(0.05)
    got = d.read()
    assert got is not None and np.all(np.abs(got - q) <= cmap.resolution / 2 + 1e-9)
    d.close()
    peer.shutdown()
