"""Bad command-line input is one clear line naming what is wrong and a non-zero exit, never a
traceback: an index that is a file, an output directory that is a file, an unknown format
prefix, a truncated index array, and a daemon that fails to start (no exit-time traceback
from its planner's worker process)."""

import json
import shutil
import subprocess
import sys

import pytest

from rmdb_runtime.cli import main
from rmdb_runtime.errors import MocapError
from rmdb_runtime.motion.mocap.load import parse_source

from conftest import write_config

QUERY_STEM = "P1_2_7_p08"
RUN_TIMEOUT_S = 120


def _one_line(err: str) -> str:
    assert "Traceback" not in err and err.count("\n") == 1, err
    return err.strip()


def test_an_index_that_is_a_file_is_named_not_a_traceback(tmp_path, capsys):
    not_index = tmp_path / "q.json"
    not_index.write_text("{}")
    assert main(["db", "query", "--index", str(not_index), "--query", f"kinect:{tmp_path}/x.csv"]) == 1
    assert _one_line(capsys.readouterr().err) == (
        f"rmdb: {not_index}: not an index (a file; an index is the directory `rmdb db index --out` wrote)")


@pytest.mark.parametrize("under", [False, True])
def test_an_output_directory_that_is_a_file_is_refused_naming_the_flag(tmp_path, capsys, under):
    existing = tmp_path / "f.json"
    existing.write_text("x")
    out = existing / "idx" if under else existing
    (tmp_path / "data").mkdir()
    assert main(["db", "index", "--data", f"msrc12:{tmp_path / 'data'}", "--out", str(out)]) == 1
    err = _one_line(capsys.readouterr().err)
    assert err.startswith(f"rmdb: --out {out}: ")
    assert ("a parent of it is a file" if under else "exists and is not a directory") in err


def test_an_unknown_format_prefix_is_named_as_the_fault_not_a_missing_file(tmp_path):
    capture = tmp_path / "take.csv"
    capture.write_text("")
    with pytest.raises(MocapError, match=r"take.csv: unknown format prefix 'wav:'; one of bvh:, c3d:"):
        parse_source(f"wav:{capture}")
    assert parse_source(f"kinect:{capture}") == ("kinect", capture)
    with pytest.raises(MocapError, match="unknown capture format '.wav'"):   # a bare path: its extension
        parse_source(str(tmp_path / "take.wav"))


@pytest.mark.data
def test_a_truncated_index_array_says_rebuild_the_index(shared_data, tmp_path, capsys):
    from rmdb_runtime.motiondb.index import build_index

    data = tmp_path / "one"
    data.mkdir()
    for ext in (".csv", ".tagstream"):
        shutil.copy(shared_data / "msrc12" / f"{QUERY_STEM}{ext}", data)
    build_index(f"msrc12:{data}", tmp_path / "idx", jobs=1)
    dp = tmp_path / "idx" / json.loads((tmp_path / "idx" / "manifest.json").read_text())["arrays"]["dp"]
    dp.write_bytes(dp.read_bytes()[: dp.stat().st_size // 2])
    assert main(["db", "query", "--index", str(tmp_path / "idx"),
                 "--query", f"kinect:{data / QUERY_STEM}.csv@3-6"]) == 1
    err = _one_line(capsys.readouterr().err)
    assert str(dp) in err and "truncated or corrupt; rebuild the index with `rmdb db index`" in err


@pytest.mark.parametrize("override, message", [
    ({"rules.directory": "/nonexistent/rules"}, "/nonexistent/rules: rule directory does not exist"),
    ({"console.listen": "0.0.0.0:18931"}, "console.listen: 0.0.0.0 is not a loopback address"),
])
def test_a_daemon_that_fails_after_starting_its_planner_exits_1_with_only_its_error(tmp_path, override, message):
    # the shipped executor.planner is "process": its worker is started before these are checked
    cfg = write_config(tmp_path, **{"executor.planner": "process", **override})
    proc = subprocess.run([sys.executable, "-m", "rmdb_runtime.cli", "run", "--config", str(cfg)],
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert proc.returncode == 1
    assert "Exception ignored" not in proc.stderr and "Bad file descriptor" not in proc.stderr, proc.stderr
    assert message in _one_line(proc.stderr.splitlines()[-1] + "\n") and proc.stderr.count("Traceback") == 0


@pytest.mark.parametrize("override", [{"rules.directory": "/nonexistent/rules"},
                                      {"console.listen": "0.0.0.0:18931"}])
def test_a_runtime_that_fails_to_build_leaves_no_planner_worker_running(tmp_path, override):
    # the cause of the exit-time "Exception ignored ... Bad file descriptor": the worker the
    # failed constructor left to the garbage collector and atexit, which race (so the CLI
    # test above catches it only sometimes; this one every time)
    import multiprocessing

    from rmdb_runtime.config import load_config
    from rmdb_runtime.daemon.app import Runtime
    from rmdb_runtime.errors import RmdbError

    cfg = load_config(write_config(tmp_path, **{"executor.planner": "process", **override}))
    before = {p.pid for p in multiprocessing.active_children()}   # other tests' pools (loky) stay
    with pytest.raises(RmdbError):
        Runtime(cfg)
    assert {p.pid for p in multiprocessing.active_children()} == before
