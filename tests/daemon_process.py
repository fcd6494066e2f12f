"""A real `rmdb run` on a given config (the conftest `daemon` fixture runs only the shipped one)."""

import contextlib
import subprocess
import sys
import time

from conftest import REPO


@contextlib.contextmanager
def running_daemon(cfg, sock):
    """Start `rmdb run --config cfg`, wait until `sock` answers ping, yield the process; kill
    it afterwards if the test did not end it."""
    from rmdb_runtime.client import request

    proc = subprocess.Popen([sys.executable, "-m", "rmdb_runtime.cli", "--config", str(cfg), "run"],
                            cwd=REPO, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(1200):  # a first start on a fresh machine compiles the numba kernels
            if proc.poll() is not None:
                raise RuntimeError(f"daemon exited early: {proc.stderr.read()}")
            if sock.exists():
                try:
                    request(sock, "ping", timeout_s=1)
                    break
                except Exception:  # noqa: BLE001 - not ready yet
                    pass
            time.sleep(0.05)
        else:
            raise RuntimeError("daemon did not come up")
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
