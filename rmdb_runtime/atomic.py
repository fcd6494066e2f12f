"""Atomic file writes: write a temp file beside the target, fsync, then rename over it.

A target that exists and is not a regular file (/dev/null, /dev/stdout, a named pipe) is written
in place: renaming over it would replace the device with a file, and every process writing to
/dev/null afterwards would fill that file."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb"):
    """Open a temp file next to `path`; on clean exit it replaces `path`, else it vanishes."""
    path = Path(path)
    if _is_special(path):
        with open(path, mode) as fh:
            yield fh
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _is_special(path: Path) -> bool:
    """An existing target that is no regular file (a device, a pipe, a socket)."""
    try:
        return not stat.S_ISREG(os.stat(path).st_mode)
    except (FileNotFoundError, NotADirectoryError):
        return False


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_open(path, "w") as fh:
        fh.write(text)


def output_directory(path: str | os.PathLike, flag: str = "--out") -> Path:
    """`path` made a directory (with its parents) for output; RmdbError naming `flag` when it,
    or a parent, exists as something else (a file): one line, not mkdir's traceback."""
    from .errors import RmdbError

    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise RmdbError(f"{flag} {path}: exists and is not a directory (an output directory is "
                        "made here)") from None
    except NotADirectoryError:
        raise RmdbError(f"{flag} {path}: a parent of it is a file, not a directory") from None
    except OSError as exc:
        raise RmdbError(f"{flag} {path}: cannot make the directory: {exc.strerror}") from None
    return path
