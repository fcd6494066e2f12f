"""A serial link that dies and comes back, on a real daemon and the real clock.

socat's pty pair stands in for the USB-serial adapter; the test's far end is the robot: it
decodes every frame it receives. Killing socat mid-gesture must end in a hold, motion must
be refused while the link is down, and after socat returns the robot must see no step:
every frame within the per-tick velocity limit of the one before it, across the gap too.
"""

import threading
import time

import numpy as np
import pytest

from rmdb_runtime.drivers import DEFAULT_CHANNEL_MAP
from rmdb_runtime.drivers.calibration import load_channel_map
from rmdb_runtime.drivers.serial_port import FrameParser

pytestmark = [pytest.mark.realclock, pytest.mark.services]

RATE_HZ = 30.0


class FarEnd(threading.Thread):
    """The robot's side of the pty pair: reads and decodes setpoint frames, one list per
    connection, reopening the port whenever it comes back."""

    def __init__(self, path, cmap):
        super().__init__(daemon=True)
        self.path, self.cmap = path, cmap
        self.segments: list[list[np.ndarray]] = []
        self.stop = threading.Event()

    def run(self):
        import serial

        while not self.stop.is_set():
            try:
                port = serial.Serial(str(self.path), timeout=0.02)
            except (OSError, serial.SerialException):
                time.sleep(0.01)
                continue
            frames, parser = [], FrameParser(b"\xa5\x5a")
            self.segments.append(frames)
            try:
                while not self.stop.is_set():
                    for ftype, _seq, payload in parser.feed(port.read(4096)):
                        if ftype == 0x01:
                            frames.append(self.cmap.from_raw(np.frombuffer(payload, np.uint8)))
            except (OSError, serial.SerialException):
                pass
            finally:
                port.close()


def test_socat_killed_and_restarted_mid_gesture_holds_refuses_and_resumes_without_a_step(
        robot, socat_pair, real_daemon):
    a, b, restart, kill = socat_pair
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    far = FarEnd(b, cmap)
    far.start()
    d = real_daemon(**{"driver.name": "serial", "driver.serial.url": str(a),
                       "driver.serial.reconnect_initial_s": 0.05, "driver.serial.reconnect_max_s": 0.2})
    assert d.request("gesture", {"name": "SPREAD_BOTH"})["ok"]
    time.sleep(0.6)
    kill()                                                  # the adapter is pulled mid-gesture
    time.sleep(0.3)
    refused = d.request("gesture", {"name": "YES"})
    held = d.status()
    time.sleep(0.86)
    restart()
    t0 = time.monotonic()
    while True:  # a fresh pty may fail once more while socat settles: wait for a clean return
        after = d.status()
        if after["driver"]["state"] == "ok" and "reconnected" in after["executor"]["hold_reason"]:
            break
        assert time.monotonic() - t0 < 5, f"the driver did not reconnect: {after['driver']}"
        time.sleep(0.05)
    resumed = d.request("gesture", {"name": "SPREAD_BOTH"})
    time.sleep(2.0)
    final = d.status()
    far.stop.set()
    far.join(2)
    assert d.terminate() == 0

    assert not refused["ok"] and refused["error"]["code"] == "driver_fault", refused
    assert held["executor"]["holding"] and held["executor"]["faulted"]
    assert after["executor"]["holding"]
    assert resumed["ok"], resumed
    assert final["driver"]["frames_over_velocity"] == 0     # the executor never asked for a step
    assert final["executor"]["reconnections"] >= 1

    step = robot.velocity_limit / RATE_HZ + cmap.resolution  # one tick plus wire quantisation
    segments = [s for s in far.segments if s]
    assert len(segments) >= 2, [len(s) for s in far.segments]
    for frames in segments:
        q = np.array(frames)
        worst = (np.abs(np.diff(q, axis=0)) / step).max()
        assert worst <= 1.0 + 1e-9, f"a frame {worst:.2f}x over the per-tick velocity limit"
    # across each outage: the robot's last frame before it and its first after it (at most
    # one frame may be lost in the pty when the adapter goes)
    for before, after_gap in zip(segments, segments[1:]):
        gap = np.abs(after_gap[0] - before[-1]) / step
        assert gap.max() <= 2.0 + 1e-9, f"reconnection stepped {gap.max():.2f}x the per-tick limit"
    assert len(segments[-1]) > 60                          # frames flow again after the resume
