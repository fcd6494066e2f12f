"""A built wheel works outside the checkout: config.yaml, database/, rules/ and scenarios/ travel
inside it (rmdb_runtime/shipped/, found by rmdb_runtime/paths.py), so an installed daemon starts
on its shipped config and serves `rmdb gesture --list`."""

import ast
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO

COPY_IGNORE = shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "__pycache__", "*.pyc",
                                     ".pytest_cache", ".hypothesis", "demo-report-*", "reports")


def _build_wheel(tmp_path: Path) -> Path:
    """The wheel of a clean copy of the checkout (no stale build/ in the tree, none left there)."""
    src = tmp_path / "src"
    shutil.copytree(REPO, src, ignore=COPY_IGNORE)
    out = tmp_path / "whl"
    for isolation in ([], ["--no-build-isolation"]):      # offline: the venv's own setuptools
        r = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "-w", str(out), "--no-deps", "-q",
                            *isolation], capture_output=True, text=True, timeout=600)
        wheels = list(out.glob("rmdb_runtime-*.whl"))
        if r.returncode == 0 and wheels:
            return wheels[0]
    pytest.skip(f"pip cannot build the wheel here: {r.stderr[-500:]}")


def _installed_env(tmp_path: Path, wheel: Path) -> dict:
    """Install the wheel (no dependencies: this venv's serve) into a target directory; the
    environment that imports it from there, not from the checkout."""
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "RMDB_CONFIG", "RMDB_DATA_DIR")}
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    env.update(PYTHONPATH=str(site), HOME=str(tmp_path / "home"),
               NUMBA_CACHE_DIR=os.environ.get("NUMBA_CACHE_DIR", str(cache / "rmdb" / "numba")))
    return env


def test_a_checkout_finds_its_own_shipped_files_and_the_data_directory_overrides(monkeypatch, tmp_path):
    from rmdb_runtime.paths import SHIPPED, data_directory, shipped

    monkeypatch.delenv("RMDB_DATA_DIR", raising=False)
    assert data_directory() == REPO and shipped("database/robot.yaml") == REPO / "database" / "robot.yaml"
    assert all((REPO / name).exists() for name in SHIPPED)
    setup_py = ast.parse((REPO / "setup.py").read_text())
    packed = next(ast.literal_eval(n.value) for n in setup_py.body
                  if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "SHIPPED")
    assert packed == SHIPPED, "setup.py packs what paths.py looks for"
    monkeypatch.setenv("RMDB_DATA_DIR", str(tmp_path))
    assert shipped("config.yaml") == tmp_path / "config.yaml"


@pytest.mark.services
def test_an_installed_wheel_runs_the_daemon_on_its_shipped_config(tmp_path):
    wheel = _build_wheel(tmp_path)
    env = _installed_env(tmp_path, wheel)
    away = tmp_path / "elsewhere"
    away.mkdir()

    def rmdb(*args, timeout=60):
        return subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", *args], cwd=away, env=env,
                              capture_output=True, text=True, timeout=timeout)

    where = subprocess.run([sys.executable, "-c", "import rmdb_runtime.paths as p; print(p.data_directory())"],
                           cwd=away, env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(where) == tmp_path / "site" / "rmdb_runtime" / "shipped"
    for name in ("config.yaml", "database/robot.yaml", "database/gestures/POINT.yaml", "rules", "scenarios"):
        assert (Path(where) / name).exists(), name

    sock = tmp_path / "control.sock"
    proc = subprocess.Popen([sys.executable, "-m", "rmdb_runtime.cli", "--socket", str(sock), "run"],
                            cwd=away, env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300   # a cold numba cache compiles the kernels first
        while not sock.exists():
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the installed daemon did not come up"
            time.sleep(0.1)
        r = rmdb("--socket", str(sock), "gesture", "--list")
        assert r.returncode == 0, r.stderr
        assert "POINT" in r.stdout and "GAZE" in r.stdout
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
