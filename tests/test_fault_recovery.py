"""A serial link that dies and comes back, on a real daemon and the real clock.

socat's pty pair stands in for the USB-serial adapter; the test's far end is the robot: it
decodes every frame it receives. Killing socat mid-gesture must end in a hold, motion must
be refused while the link is down, and after socat returns the robot must see no step:
every frame within the per-tick velocity limit of the one before it, across the gap too.
"""

import time

import numpy as np
import pytest

from rmdb_runtime.bench.realclock_soak import FarEnd
from rmdb_runtime.drivers import DEFAULT_CHANNEL_MAP
from rmdb_runtime.drivers.calibration import load_channel_map

pytestmark = [pytest.mark.realclock, pytest.mark.services]

RATE_HZ = 30.0
SERIAL_FAST_RECONNECT = {"driver.name": "serial", "driver.serial.reconnect_initial_s": 0.05,
                         "driver.serial.reconnect_max_s": 0.2}


def _link_pulled_mid_gesture(real_daemon, socat_pair, gesture_s: float, far=None,
                             reconnect=SERIAL_FAST_RECONNECT, **overrides):
    """A real daemon on the serial driver over socat (`far`, the robot's end, started first
    when given; `reconnect` its driver settings), playing a gesture for `gesture_s` when
    socat is killed; returns it 0.3 s into the outage."""
    a, _, _, kill = socat_pair
    if far is not None:
        far.start()
    d = real_daemon(**reconnect, **{"driver.serial.url": str(a)}, **overrides)
    assert d.request("gesture", {"name": "SPREAD_BOTH"})["ok"]
    time.sleep(gesture_s)
    kill()                                                  # the adapter is pulled mid-gesture
    time.sleep(0.3)
    return d


def test_socat_killed_and_restarted_mid_gesture_holds_refuses_and_resumes_without_a_step(
        robot, socat_pair, real_daemon):
    a, b, restart, kill = socat_pair
    far = FarEnd(b, robot, load_channel_map(DEFAULT_CHANNEL_MAP, robot), RATE_HZ)
    d = _link_pulled_mid_gesture(real_daemon, socat_pair, 0.6, far)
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

    # the far end checked every frame: within one tick's velocity limit of the one before
    # (plus wire quantisation), and across each outage within two (frames still in the pty
    # when the adapter goes never arrive: under load the test's far end lets 4 pile up)
    assert far.connections >= 2, far.frames_by_connection
    assert far.out_of_limits == 0 and far.over_velocity == 0, far.worst_step_ratio
    assert far.over_velocity_across_gap == 0, far.report()["reconnections"]
    assert far.frames_by_connection[-1] > 60               # frames flow again after the resume


def test_a_killed_socat_leaves_no_link_to_a_pts_number_another_pty_may_get(tmp_path):
    """SIGKILLed socat cannot remove its links: they pointed at pts numbers the kernel gives
    to the next pty made on the machine (another session's test), and the soak's far end and
    daemon opened those and read or wrote a foreign stream (frames 20x over the limit in a
    connection at the far end, none at the driver). Pulling the adapter takes its links."""
    from rmdb_runtime.bench.realclock_soak import SocatPair

    pair = SocatPair(tmp_path / "ttyA", tmp_path / "ttyB")
    for _ in range(2):  # a restart too
        pair.start()
        assert pair.far_path() == str((tmp_path / "ttyB").resolve())
        pair.kill()
        assert not (tmp_path / "ttyA").is_symlink() and not (tmp_path / "ttyB").is_symlink()
        assert pair.far_path() is None


def _clamped_ticks_at_exit(log: str) -> int:
    """The executor's clamp count from the daemon's last log line ("stopped after ...")."""
    import re

    found = re.findall(r"stopped after \d+ ticks \(\d+ missed, (\d+) clamped\)", log)
    assert found, f"no final stats line in the daemon log:\n{log[-2000:]}"
    return int(found[-1])


def _sigterm_in_an_outage_then_link_back(robot, socat_pair, real_daemon, back_after_s: float,
                                         reconnect=SERIAL_FAST_RECONNECT):
    """SIGTERM 0.3 s into an outage, socat back `back_after_s` after it: the ease must go on
    from the frame the robot last received, unclamped, no step at the far end, to neutral."""
    a, b, restart, kill = socat_pair
    cmap = load_channel_map(DEFAULT_CHANNEL_MAP, robot)
    far = FarEnd(b, robot, cmap, RATE_HZ)
    d = _link_pulled_mid_gesture(real_daemon, socat_pair, 0.8, far, reconnect)
    held = d.status()
    d.proc.send_signal(15)                                  # SIGTERM while the link is down
    time.sleep(back_after_s)
    restart()
    code = d.proc.wait(30)
    time.sleep(0.2)
    far.stop.set()
    far.join(2)
    log = d.log()

    assert held["executor"]["faulted"], held["driver"]
    assert code == 0, log[-2000:]
    assert _clamped_ticks_at_exit(log) == 0, log[-3000:]
    assert far.connections >= 2, far.frames_by_connection
    assert far.out_of_limits == 0 and far.over_velocity == 0, far.report()["worst_events"]
    assert far.over_velocity_across_gap == 0, far.report()["reconnections"]
    # the ease ran on the robot after the link came back, and ended at neutral
    assert far.frames_by_connection[-1] > 30, far.frames_by_connection
    assert np.abs(far._last - robot.neutral).max() < 2 * cmap.resolution.max(), far._last
    assert "the ease is abandoned" not in log, log[-3000:]


def test_sigterm_during_a_serial_outage_eases_to_neutral_from_the_robots_pose_unclamped(
        robot, socat_pair, real_daemon):
    """A lab found ~50 clamped frames here: the ease had run on while nothing was sent, and
    the reconnection dropped the robot behind it."""
    _sigterm_in_an_outage_then_link_back(robot, socat_pair, real_daemon, 1.0)


def test_a_link_back_late_in_the_shutdown_wait_is_used_with_the_shipped_backoff(
        robot, socat_pair, real_daemon):
    """The shipped retry delay doubles from 0.1 s to 5 s: by SIGTERM + 3.5 s the retries were
    3.2 s apart, the next one fell after `shutdown_link_wait_s` (5 s) and a lab found the
    ease abandoned 1.03 rad from neutral with the link up. While the ease waits the driver
    retries at its shortest delay, so the link is found and the ease finishes."""
    shipped_reconnect = {"driver.name": "serial"}
    _sigterm_in_an_outage_then_link_back(robot, socat_pair, real_daemon, 3.5, shipped_reconnect)


def test_sigterm_during_a_serial_outage_that_never_ends_exits_after_the_link_wait(
        robot, socat_pair, real_daemon):
    """The ease waits for a lost link only `executor.shutdown_link_wait_s`: with the adapter
    gone for good the daemon still ends, cleanly, leaving the robot holding its last frame."""
    wait_s = 1.0
    d = _link_pulled_mid_gesture(real_daemon, socat_pair, 0.5,
                                 **{"executor.shutdown_link_wait_s": wait_s})
    t0 = time.monotonic()
    d.proc.send_signal(15)
    code = d.proc.wait(30)
    took_s = time.monotonic() - t0
    log = d.log()
    assert code == 0, log[-2000:]
    assert "the ease is abandoned" in log, log[-2000:]
    assert wait_s <= took_s < wait_s + 10.0, took_s
