"""Atomic writes replace a regular file whole, and leave a device or a pipe what it is."""

import os
import stat
import threading

import pytest

from rmdb_runtime.atomic import atomic_open, atomic_write_text


def test_a_failed_write_leaves_the_old_file_and_no_temp(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_open(target, "w") as fh:
            fh.write("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_a_named_pipe_is_written_through_and_stays_a_pipe(tmp_path):
    """`--json /dev/null` renamed a regular file over /dev/null: every later write by any
    process to /dev/null then filled a file (34 GB in RAM on the shared machine). A pipe
    stands in for the device here."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    atomic_write_text(fifo, '{"ok": true}\n')
    reader.join(timeout=10)
    assert got == ['{"ok": true}\n']
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["pipe"]
