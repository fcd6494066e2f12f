"""The interaction log never breaks an interaction: private modes, counted failures, retried
records, a bounded queue, strict JSON; and a real daemon whose log disk goes away.

Tests run as root here, and root ignores permission bits, so "cannot be written" is a path
under a regular file (`<tmp>/afile/log.jsonl`): no user can create a directory there.
"""

import json
import os
import stat
import time

import numpy as np
import pytest

from rmdb_runtime.client import request
from rmdb_runtime.daemon.interaction_log import InteractionLog, json_line

from conftest import rmdb


def _lines(path):
    return [json.loads(line, parse_constant=_no_constant) for line in path.read_text().splitlines()]


def _no_constant(name):
    raise AssertionError(f"non-strict JSON constant {name} in the log")


def _blocked(tmp_path):
    """A log path whose directory cannot be created (its parent is a regular file)."""
    afile = tmp_path / "afile"
    afile.write_text("not a directory\n")
    return afile, afile / "log.jsonl"


def _unblock(afile):
    afile.unlink()   # the log creates the directory itself on its next write


def test_the_log_file_is_0600_in_a_directory_it_creates_0700(tmp_path):
    path = tmp_path / "new" / "private" / "log.jsonl"
    log = InteractionLog(path)
    assert log.write({"event": "utterance", "utterance": "hello"})
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert _lines(path) == [{"event": "utterance", "utterance": "hello"}]


def test_an_existing_world_readable_log_is_made_private_on_first_write(tmp_path):
    path = tmp_path / "log.jsonl"
    path.write_text('{"old": 1}\n')
    path.chmod(0o644)
    InteractionLog(path).write({"new": 2})
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert _lines(path) == [{"old": 1}, {"new": 2}]


def test_a_failed_write_is_counted_kept_and_lands_when_the_disk_is_back(tmp_path):
    afile, path = _blocked(tmp_path)
    log = InteractionLog(path)
    for i in range(3):
        assert log.write({"n": i}) is False           # never raises
    st = log.status()
    assert st["failed_writes"] == 3 and st["pending"] == 3 and st["written"] == 0
    assert st["dropped"] == 0 and "FileExistsError" in st["last_error"]
    _unblock(afile)
    assert log.write({"n": 3})
    assert [r["n"] for r in _lines(path)] == [0, 1, 2, 3]    # nothing lost, in order
    st = log.status()
    assert st["pending"] == 0 and st["written"] == 4 and st["failed_writes"] == 3
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only directory anyway")
def test_a_read_only_directory_is_a_counted_failure_then_retried_after_chmod_back(tmp_path):
    d = tmp_path / "logs"
    d.mkdir()
    log = InteractionLog(d / "log.jsonl")
    d.chmod(0o500)
    try:
        assert log.write({"n": 0}) is False and log.status()["failed_writes"] == 1
    finally:
        d.chmod(0o700)
    assert log.write({"n": 1}) and [r["n"] for r in _lines(d / "log.jsonl")] == [0, 1]


def test_waiting_records_are_bounded_and_the_oldest_dropped_are_counted(tmp_path):
    afile, path = _blocked(tmp_path)
    log = InteractionLog(path, max_pending=5)
    for i in range(8):
        log.write({"n": i})
    st = log.status()
    assert st["pending"] == 5 and st["dropped"] == 3 and st["failed_writes"] == 8
    _unblock(afile)
    log.write({"n": 8})
    assert [r["n"] for r in _lines(path)] == [3, 4, 5, 6, 7, 8]   # the 5 newest waiting, then 8
    assert log.status()["dropped"] == 3 and log.status()["pending"] == 0


def test_a_directory_that_cannot_be_created_at_start_is_reported_and_retried_later(tmp_path, caplog):
    afile, path = _blocked(tmp_path)
    log = InteractionLog(path)                  # no traceback: the daemon starts
    assert "cannot create its directory" in caplog.text and str(path) in caplog.text
    st = log.status()
    assert st["last_error"] and st["failed_writes"] == 0 and st["pending"] == 0
    _unblock(afile)
    assert log.write({"n": 0}) and _lines(path) == [{"n": 0}]


def test_non_finite_numbers_and_numpy_values_are_written_as_strict_json(tmp_path):
    path = tmp_path / "log.jsonl"
    log = InteractionLog(path)
    log.write({"score": float("nan"), "at": [1.0, float("inf"), -float("inf")],
               "nested": {"x": np.float32(0.5), "v": np.array([1.0, np.nan])}, "n": np.int64(3)})
    assert _lines(path) == [{"score": None, "at": [1.0, None, None],
                             "nested": {"x": 0.5, "v": [1.0, None]}, "n": 3}]
    assert json_line({"a": 1}) == '{"a": 1}\n'


def test_the_selector_still_exports_the_interaction_log():
    from rmdb_runtime.daemon import selector

    assert selector.InteractionLog is InteractionLog


def test_a_log_turned_off_writes_nothing_and_reports_no_path():
    log = InteractionLog(None)
    assert log.write({"n": 1}) and log.records == [{"n": 1}]
    assert log.status() == {"path": None, "written": 0, "failed_writes": 0, "pending": 0,
                            "dropped": 0, "last_error": None, "slowest_write_ms": 0.0}


# ---- a real daemon -------------------------------------------------------------------------

def _wait_for(predicate, timeout_s=20.0):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError("condition not reached")


@pytest.mark.realclock
def test_a_daemon_whose_log_cannot_be_written_still_answers_greets_and_catches_up(tmp_path, real_daemon):
    afile, path = _blocked(tmp_path)
    # the log's directory cannot be created: the daemon starts anyway
    d = real_daemon(**{"logging.interactions_path": str(path)})
    cfg, sock, proc = d.cfg, d.sock, d.proc
    try:
        reply = request(sock, "hear", {"sentence": "Good morning"}, timeout_s=20)
        assert reply["ok"], reply
        assert reply["result"]["event"] == "utterance" and reply["result"]["rule"]   # a record, not internal
        greeted = lambda: request(sock, "status")["result"]["rules"]["interactions"]  # noqa: E731
        before = greeted()
        assert request(sock, "person", {"id": "amy", "at": [0.3, 1.5, 1.2]})["result"]["arrived"]
        _wait_for(lambda: greeted() > before)
        st = request(sock, "status")["result"]["interaction_log"]
        assert st["path"] == str(path) and st["failed_writes"] >= 3 and st["pending"] >= 3
        assert st["written"] == 0 and st["dropped"] == 0 and st["last_error"]
        text = rmdb("--config", str(cfg), "status").stdout
        assert "interaction log" in text and "failed writes" in text and "waiting" in text

        _unblock(afile)
        reply = request(sock, "hear", {"sentence": "Where is the bathroom?"}, timeout_s=20)
        assert reply["ok"], reply
        st = request(sock, "status")["result"]["interaction_log"]
        assert st["pending"] == 0 and st["written"] >= 4
        records = _lines(path)
        assert len(records) == st["written"]
        events = [r["event"] for r in records]
        assert events.count("presence") == 1
        arrival = [r for r in records if r["event"] == "arrival"]
        assert arrival and arrival[0]["speaker"] == "amy"               # the greeting was logged
        utterances = [r["utterance"] for r in records if r["event"] == "utterance"]
        assert utterances == ["Good morning", "Where is the bathroom?"]
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
        assert proc.poll() is None
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_post_never_waits_for_the_disk_and_the_writer_thread_lands_the_record(tmp_path, monkeypatch):
    import time

    from rmdb_runtime.daemon import interaction_log as il

    real_fsync = il.os.fsync
    monkeypatch.setattr(il.os, "fsync", lambda fd: (time.sleep(0.3), real_fsync(fd)))  # a slow disk
    log = InteractionLog(tmp_path / "log.jsonl")
    t0 = time.perf_counter()
    log.post({"n": 1})
    assert time.perf_counter() - t0 < 0.05          # the event loop is not held by the fsync
    deadline = time.monotonic() + 5
    while log.status()["written"] < 1:             # the writer thread writes it, unasked
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert _lines(tmp_path / "log.jsonl") == [{"n": 1}]
    log.close()
