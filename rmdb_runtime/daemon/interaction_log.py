"""The interaction log: one strict-JSON line per interaction, the record experiments are
computed from (thesis 6.1-6.2).

It holds utterances and positions of people, so the file is 0600 in a directory created 0700.
It never breaks an interaction: a write that fails (full disk, read-only mount, a directory
that cannot be created yet) is counted and its records wait in a bounded queue, retried on
the next write and every RETRY_S, so nothing is lost when the disk comes back; only beyond
MAX_PENDING_RECORDS are the oldest dropped, and counted. Lines are appended whole and fsynced
(a crash loses at most the line being written) by a writer thread, never on the event loop:
an fsync took 0.5 s under disk load in the real-clock soak. `flush()` waits for the disk (the
selector awaits it off the loop, so a `hear` is answered once its record is on disk).
"""

from __future__ import annotations

import json
import logging
import math
import os
import threading
import time
from collections import deque
from pathlib import Path
from typing import Callable

log = logging.getLogger("rmdb.interaction_log")

FILE_MODE = 0o600
DIR_MODE = 0o700
MAX_PENDING_RECORDS = 10_000   # ~10 MB of lines kept in memory while the disk is away
RECENT_RECORDS = 100           # kept in memory for status and tests
RETRY_S = 1.0                  # the writer thread retries waiting records this often


def json_line(record: dict) -> str:
    """`record` as one line of strict JSON (RFC 8259): NaN and infinities become null, and
    values json cannot encode (numpy scalars, paths) become numbers or strings."""
    try:
        text = json.dumps(record, sort_keys=True, allow_nan=False, default=_plain)
    except ValueError:
        text = json.dumps(_finite(record), sort_keys=True, allow_nan=False, default=_plain)
    return text + "\n"


def _plain(value):
    item = getattr(value, "item", None)        # numpy scalars and 0-d arrays
    if callable(item):
        try:
            return _finite(item())
        except (TypeError, ValueError):
            pass
    tolist = getattr(value, "tolist", None)    # numpy arrays
    if callable(tolist):
        return _finite(tolist())
    return str(value)


def _finite(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


class InteractionLog:
    """Append-only JSON lines that never raise; see the module docstring."""

    def __init__(self, path: str | Path | None, max_pending: int = MAX_PENDING_RECORDS):
        self.path = Path(path).expanduser() if path else None
        self.max_pending = max_pending
        self.records: list[dict] = []  # the last few, for status and tests
        self.written = 0
        self.failed_writes = 0
        self.dropped = 0
        self.last_error: str | None = None
        self.slowest_write_ms = 0.0
        self._subscribers: list = []
        self._annotators: list = []
        self._pending: deque[bytes] = deque()   # encoded lines not yet on disk, oldest first
        self._failing = False
        self._checked_mode = False
        self._lock = threading.Lock()       # the waiting lines: appended on the loop, written off it
        self._io_lock = threading.Lock()    # one flush at a time (writer thread, flush() callers)
        self._wake = threading.Event()
        self._closed = False
        self._writer: threading.Thread | None = None
        if self.path is not None:
            try:
                self._ensure_dir()
            except OSError as exc:   # not fatal: the daemon starts, records wait and are retried
                self._failed(exc, "cannot create its directory; records are kept and retried",
                             count=False)

    def subscribe(self, callback) -> Callable[[], None]:
        """callback(record) after each record is written (or queued); returns the call that
        unsubscribes. A callback that raises is logged, never breaks the write."""
        self._subscribers.append(callback)
        return lambda: self._subscribers.remove(callback) if callback in self._subscribers else None

    def annotate(self, fields: Callable[[dict], dict]) -> None:
        """fields(record) -> extra keys for every record from now on (an experiment's tags,
        e.g. the demo's system and response time)."""
        self._annotators.append(fields)

    def write(self, record: dict) -> bool:
        """Queue `record` and write everything queued, blocking (scripts, tools); False if it
        is still waiting. The daemon's loop uses post()."""
        self._record(record)
        return self.flush()

    def post(self, record: dict) -> None:
        """Queue `record` for the writer thread and return at once (no disk I/O: safe on the
        event loop); flush() waits until it is on disk."""
        self._record(record)
        if self.path is None:
            return
        if self._writer is None and not self._closed:
            self._writer = threading.Thread(target=self._write_loop, name="rmdb-interaction-log",
                                            daemon=True)
            self._writer.start()
        self._wake.set()

    def _record(self, record: dict) -> None:
        for fields in self._annotators:
            record = dict(record, **fields(record))
        self.records = (self.records + [record])[-RECENT_RECORDS:]
        self._queue(record)
        for callback in list(self._subscribers):
            try:
                callback(record)
            except Exception:  # noqa: BLE001 - a subscriber's bug must not lose records
                log.exception("interaction log subscriber failed")

    def _queue(self, record: dict) -> None:
        if self.path is None:
            return
        line = json_line(record).encode("utf-8")
        with self._lock:
            self._pending.append(line)

    def _write_loop(self) -> None:
        while not self._closed:
            self._wake.wait(RETRY_S)
            self._wake.clear()
            self.flush()

    def flush(self) -> bool:
        """Append every waiting line and fsync (blocking: call it off the loop); True when
        none is left waiting."""
        with self._io_lock:
            return self._flush_locked()

    def _flush_locked(self) -> bool:
        if self.path is None or not self._pending:
            return True
        t0 = time.perf_counter()
        try:
            self._ensure_dir()
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, FILE_MODE)
            try:
                if not self._checked_mode:   # a file an older version made 0644
                    if os.fstat(fd).st_mode & 0o077:
                        os.fchmod(fd, FILE_MODE)
                    self._checked_mode = True
                while True:
                    with self._lock:
                        if not self._pending:
                            break
                        line = self._pending[0]
                    n = os.write(fd, line)
                    with self._lock:
                        if self._pending and self._pending[0] is line:
                            if n < len(line):    # a short write: the rest goes first next time
                                self._pending[0] = line[n:]
                                continue
                            self._pending.popleft()
                    self.written += 1
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError as exc:
            self._failed(exc, f"write failed; {len(self._pending)} records waiting")
            self._bound_pending()
            return False
        finally:
            self.slowest_write_ms = max(self.slowest_write_ms, 1e3 * (time.perf_counter() - t0))
        if self._failing:
            self._failing = False
            log.warning("interaction log %s writable again: the waiting records are written", self.path)
        return True

    def _bound_pending(self) -> None:
        """The disk is away: keep the newest max_pending lines, count the oldest dropped."""
        with self._lock:
            while len(self._pending) > self.max_pending:
                self._pending.popleft()
                self.dropped += 1
                if self.dropped == 1 or self.dropped % 1000 == 0:
                    log.error("interaction log %s: %d records dropped (more than %d waiting)",
                              self.path, self.dropped, self.max_pending)

    def close(self) -> None:
        """A last flush (at shutdown); says how many records are lost if the disk is still away."""
        self._closed = True
        self._wake.set()
        if not self.flush():
            log.error("interaction log %s: %d records could not be written before exit",
                      self.path, len(self._pending))

    def status(self) -> dict:
        return {"path": str(self.path) if self.path else None, "written": self.written,
                "failed_writes": self.failed_writes, "pending": len(self._pending),
                "dropped": self.dropped, "last_error": self.last_error,
                "slowest_write_ms": round(self.slowest_write_ms, 3)}

    def _ensure_dir(self) -> None:
        parent = self.path.parent
        if parent.is_dir():
            return
        # parents=True creates the ancestors with the default mode; ours is private
        parent.parent.mkdir(parents=True, exist_ok=True)
        parent.mkdir(mode=DIR_MODE, exist_ok=True)
        os.chmod(parent, DIR_MODE)   # mkdir's mode is masked by the umask

    def _failed(self, exc: OSError, what: str, count: bool = True) -> None:
        self.failed_writes += count
        self.last_error = f"{type(exc).__name__}: {exc}"
        if not self._failing:          # once per outage, not once per record
            self._failing = True
            log.error("interaction log %s: %s (%s)", self.path, what, self.last_error)
