import asyncio
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings as hypothesis_settings
from hypothesis.configuration import set_hypothesis_home_dir
from hypothesis.database import DirectoryBasedExampleDatabase

from rmdb_runtime.experiments.harness import config_copy
from rmdb_runtime.robot import DEFAULT_DESCRIPTION, load_description
from rmdb_runtime.robot.collision import SelfCollisionChecker

REPO = Path(__file__).resolve().parents[1]

# Hypothesis never writes into the checkout: its storage lives in the user's cache. Under CI
# (CI or RMDB_CI set; tools/run-tests sets RMDB_CI) it is derandomized with no example
# database, so a run is reproducible and a failure found once does not replay forever; a
# developer's runs stay random and keep their examples in the cache.
HYPOTHESIS_HOME = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rmdb" / "hypothesis"
set_hypothesis_home_dir(HYPOTHESIS_HOME)
hypothesis_settings.register_profile("ci", derandomize=True, database=None)
hypothesis_settings.register_profile("dev", database=DirectoryBasedExampleDatabase(HYPOTHESIS_HOME / "examples"))
hypothesis_settings.load_profile(os.environ.get("RMDB_HYPOTHESIS_PROFILE")
                                 or ("ci" if os.environ.get("CI") or os.environ.get("RMDB_CI") else "dev"))


@pytest.fixture(scope="session")
def robot():
    return load_description(DEFAULT_DESCRIPTION)


@pytest.fixture(scope="session")
def checker(robot):
    c = SelfCollisionChecker(robot)
    c.warm_up()
    return c


@pytest.fixture
def socat_pair(tmp_path):
    """A real pty pair from socat: (driver end, far end, restart(), kill())."""
    if not shutil.which("socat"):
        pytest.skip("socat is not installed (.ci/run installs it)")
    a, b = tmp_path / "ttyA", tmp_path / "ttyB"
    state = {}

    def start():
        state["proc"] = subprocess.Popen(
            ["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"],
            stderr=subprocess.DEVNULL)
        for _ in range(200):
            if a.exists() and b.exists():
                return
            time.sleep(0.01)
        raise RuntimeError("socat did not create the pty pair")

    def kill():
        p = state.get("proc")
        if p and p.poll() is None:
            p.terminate()
            p.wait()
        for _ in range(100):
            if not a.exists():
                break
            time.sleep(0.01)

    start()
    yield a, b, start, kill
    kill()


def write_config(tmp_path: Path, **overrides) -> Path:
    """A copy of the shipped config with absolute paths, a private socket and overrides
    given as dotted keys: write_config(tmp, **{"driver.mock.record_path": "..."})."""
    return config_copy(tmp_path, overrides)


def written_yaml(tmp_path: Path, text: str, name: str = "bad.yaml") -> Path:
    """`text` as the file tmp_path/name: a hand-written config under test, often a bad one."""
    path = tmp_path / name
    path.write_text(text)
    return path


def recv_lines(conn, lines: int = 1) -> bytes:
    """What `conn` sends until `lines` newlines have come or it hangs up."""
    buf = b""
    while buf.count(b"\n") < lines:
        chunk = conn.recv(65536)
        if not chunk:
            break
        buf += chunk
    return buf


def raw_exchange(path, payload: bytes, replies: int = 1, timeout_s: float = 5.0) -> list:
    """`payload` sent as is on the control socket at `path` (no client library between: the
    test sends what a client would not), and the first `replies` reply lines, parsed."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(timeout_s)
        s.connect(str(path))
        s.sendall(payload)
        buf = recv_lines(s, replies)
    assert buf, f"no reply to {payload[:60]!r}"
    return [json.loads(line) for line in buf.splitlines()]


def hear_through_file_microphone(cfg: Path, log: Path, wait_s: float = 90.0) -> tuple[list[dict], dict]:
    """A real daemon (real clock) on `cfg` until its interaction log `log` has an utterance
    (or `wait_s` passed): (the log's records, the daemon's status then)."""
    import json

    from rmdb_runtime.config import load_config
    from rmdb_runtime.daemon.app import Runtime

    async def main():
        rt = Runtime(load_config(cfg))
        task = asyncio.create_task(rt.run())
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            await asyncio.sleep(0.05)
            if log.exists() and any(json.loads(line).get("event") == "utterance"
                                    for line in log.read_text().splitlines()):
                break
        status = rt.status()
        rt.shutdown()
        assert await asyncio.wait_for(task, 60) == 0
        return [json.loads(line) for line in log.read_text().splitlines()], status

    return asyncio.run(main())


def rmdb(*args, timeout=30, check=False):
    """Run the CLI as a user would (a subprocess)."""
    return subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", *args], capture_output=True,
                          text=True, timeout=timeout, check=check, cwd=REPO)


@pytest.fixture
def daemon(tmp_path):
    """A real `rmdb run` with the mock driver; yields (config path, process, tmp dir); its
    stderr is tmp/daemon.log."""
    d = RealDaemon(write_config(tmp_path, **{"driver.mock.record_path": str(tmp_path / "record.npz")}),
                   tmp_path)
    yield d.cfg, d.proc, tmp_path
    d.kill()


def random_poses(robot, n, seed=0):
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper, (n, robot.n_channels))


def reachable_poses(robot, n, seed=0, rate_hz=30.0, start=None):
    """A random walk of n frames a driver may send in a row: each within the per-frame
    velocity limit of the one before (the wire-level limit), starting at `start` or a
    random pose."""
    rng = np.random.default_rng(seed)
    step = robot.velocity_limit / rate_hz
    q = random_poses(robot, 1, seed)[0] if start is None else np.asarray(start, float)
    out = []
    for _ in range(n):
        q = np.clip(q + rng.uniform(-step, step), robot.lower, robot.upper)
        out.append(q)
    return np.array(out)


def _free_port():
    import socket as _s

    with _s.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RedisServer:
    """A real redis-server on a free loopback port, owned by the test (can stop/restart)."""

    def __init__(self, tmp_path):
        if not shutil.which("redis-server"):
            pytest.skip("redis-server is not installed (.ci/run installs it)")
        self.port = _free_port()
        self.dir = tmp_path
        self.proc = None
        self.url = f"redis://127.0.0.1:{self.port}/0"

    def start(self):
        self.proc = subprocess.Popen(
            ["redis-server", "--port", str(self.port), "--bind", "127.0.0.1", "--save", "",
             "--appendonly", "no", "--dir", str(self.dir)], stdout=subprocess.DEVNULL)
        import socket as _s

        for _ in range(200):
            try:
                with _s.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return self
            except OSError:
                time.sleep(0.02)
        raise RuntimeError("redis-server did not start")

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait()


@pytest.fixture
def redis_server(tmp_path):
    server = RedisServer(tmp_path).start()
    yield server
    server.stop()


@pytest.fixture(scope="session")
def redis_url(tmp_path_factory):
    """RMDB_REDIS_URL when CI started a server, else a private one for the session."""
    url = os.environ.get("RMDB_REDIS_URL")
    if url:
        yield url
        return
    server = RedisServer(tmp_path_factory.mktemp("redis")).start()
    yield server.url
    server.stop()


@pytest.fixture(scope="session")
def shared_data():
    """../shared/data (or $RMDB_SHARED_DATA): the real captures, speech and photos."""
    root = Path(os.environ.get("RMDB_SHARED_DATA", REPO.parent / "shared" / "data"))
    if not root.is_dir():
        pytest.skip(f"shared data not found at {root} (set RMDB_SHARED_DATA)")
    return root


async def start_runtime(cfg_path):
    """A Runtime on `cfg_path` running in this loop (virtual clock: as fast as the CPU allows),
    returned once its control server is up, with its task."""
    from rmdb_runtime.config import load_config
    from rmdb_runtime.daemon.app import Runtime

    rt = Runtime(load_config(cfg_path), clock_speed=None)  # virtual clock: as fast as the CPU allows
    task = asyncio.create_task(rt.run())
    await wait_ready(rt, task)
    return rt, task


async def wait_ready(rt, task, timeout_s: float = 60.0):
    """Until `rt` is ready (its control server up); raises what run() raised if it ended."""
    ready = asyncio.create_task(rt.ready.wait())
    await asyncio.wait({ready, task}, timeout=timeout_s, return_when=asyncio.FIRST_COMPLETED)
    ready.cancel()
    if task.done():
        task.result()
        raise AssertionError("the runtime ended before it was ready")
    assert rt.ready.is_set(), f"the runtime was not ready within {timeout_s} s"


async def stop_runtime(rt, task):
    rt.shutdown()
    assert await asyncio.wait_for(task, 60) == 0


class RealDaemon:
    """A real `rmdb run` subprocess on the real clock, driven through its control socket the
    way a lab drives it. `alive()` is the liveness probe the realclock tests share: the socket
    answers within `timeout_s` and the executor is still ticking."""

    def __init__(self, cfg: Path, tmp_path: Path, env: dict | None = None, start_timeout_s: float = 120.0):
        """env: variables set for the daemon on top of ours (NUMBA_CACHE_DIR: a cold cache);
        start_timeout_s: how long it may take to answer ping (a first start on a fresh machine
        compiles the numba kernels: 30 s at load 3, 150 s at load 9)."""
        self.cfg, self.tmp = cfg, tmp_path
        self.sock = tmp_path / "control.sock"
        self.stderr_path = tmp_path / "daemon.log"
        self._stderr = open(self.stderr_path, "w")
        self.proc = subprocess.Popen([sys.executable, "-m", "rmdb_runtime.cli", "--config", str(cfg), "run"],
                                     cwd=REPO, stderr=self._stderr, text=True, env={**os.environ, **(env or {})})
        from rmdb_runtime.client import request

        deadline = time.monotonic() + start_timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"daemon exited early: {self.log()}")
            if self.sock.exists():
                try:
                    request(self.sock, "ping", timeout_s=1)
                    return
                except Exception:  # noqa: BLE001 - not ready yet
                    pass
            time.sleep(0.05)
        self.kill()
        raise RuntimeError("daemon did not come up")

    def request(self, cmd: str, args: dict | None = None, timeout_s: float = 5.0) -> dict:
        from rmdb_runtime.client import request

        return request(self.sock, cmd, args, timeout_s=timeout_s)

    def status(self, timeout_s: float = 5.0) -> dict:
        reply = self.request("status", timeout_s=timeout_s)
        assert reply["ok"], reply
        return reply["result"]

    def alive(self, window_s: float = 1.0, timeout_s: float = 3.0) -> dict:
        """Assert the daemon answers and ticks at about its rate over `window_s`; the status."""
        before = self.status(timeout_s)["executor"]
        time.sleep(window_s)
        after = self.status(timeout_s)
        ticks = after["executor"]["ticks"] - before["ticks"]
        rate_hz = after["executor"]["rate_hz"]
        assert ticks >= 0.5 * rate_hz * window_s, f"{ticks} ticks in {window_s} s: the loop is stalling"
        return after

    def terminate(self, timeout_s: float = 20.0) -> int:
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(timeout_s)

    def log(self) -> str:
        self._stderr.flush()
        return self.stderr_path.read_text()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._stderr.close()


@pytest.fixture
def real_daemon(tmp_path):
    """Factory: real_daemon(**dotted config overrides) -> a RealDaemon (killed at teardown)."""
    started = []

    def start(**overrides):
        d = RealDaemon(write_config(tmp_path, **overrides), tmp_path)
        started.append(d)
        return d

    yield start
    for d in started:
        d.kill()
