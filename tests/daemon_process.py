"""A real `rmdb run` on a given config, as a context manager (conftest's RealDaemon)."""

import contextlib

from conftest import RealDaemon


@contextlib.contextmanager
def running_daemon(cfg, sock):
    """Start `rmdb run --config cfg` (its socket at `sock`, its log beside it), wait until it
    answers ping, yield the RealDaemon; kill it afterwards if the test did not end it."""
    d = RealDaemon(cfg, sock.parent)
    try:
        yield d
    finally:
        d.kill()
