"""The shipped motion database and its builder."""

import json

import numpy as np
import pytest
import yaml

from rmdb_runtime.motiondb.store import load_database
from rmdb_runtime.motion.synthesis import ExampleSet

from conftest import REPO, rmdb

DB = REPO / "database" / "motion"


def test_shipped_database_has_every_gesture_with_ten_examples_and_its_provenance():
    db = load_database(DB)                          # np.load(allow_pickle=False) throughout
    names = {p.stem for p in (REPO / "database" / "gestures").glob("*.yaml")}
    assert set(db) == names and len(db) == 18
    assert all(e.n_examples >= (8 if e.origin == "captures" else 10) for e in db.values())
    prov = yaml.safe_load((DB / "provenance.yaml").read_text())
    assert prov["gestures"]["BOW"]["source"] == "captures"
    assert "CC BY-NC 4.0" in (DB / "ATTRIBUTION.md").read_text()
    assert all(np.isfinite(e.frames).all() for e in db.values())
    gaze = db["GAZE"]
    assert gaze.param_names == ("phi", "theta") and gaze.params[:, 0].min() < -0.5 < 0.5 < gaze.params[:, 0].max()


def test_synthesis_from_the_database_reproduces_an_example_at_its_own_parameter(robot):
    e = load_database(DB)["POINT"]
    ex = ExampleSet("POINT", np.arange(len(e.channels)), e.frames, e.key_frame, e.params, e.param_names,
                    e.params.min(axis=0), e.params.max(axis=0), c=1e-3)
    d = np.linalg.norm(e.params[:, None, :3] - e.params[None, :, :3], axis=2) + np.eye(e.n_examples)
    k = int(np.argmax(d.min(axis=1)))          # the example furthest from its nearest neighbour
    assert np.abs(ex.synthesize(e.params[k]) - e.frames[k]).max() < 1e-3


def test_authored_build_is_deterministic_and_measures_parameters_by_kinematics(robot, tmp_path):
    from rmdb_runtime.motiondb.library import GestureLibrary
    from rmdb_runtime.motiondb.build import build_authored

    lib = GestureLibrary(robot, REPO / "database" / "gestures", 30.0)
    skip = set(lib.names()) - {"GAZE", "SHAKE_BOTH"}
    a, _ = build_authored(robot, lib, skip=skip, progress=lambda m: None)
    b, _ = build_authored(robot, lib, skip=skip, progress=lambda m: None)
    for x, y in zip(a, b):
        assert np.array_equal(x.frames, y.frames) and np.array_equal(x.params, y.params)
    shake = next(e for e in a if e.name == "SHAKE_BOTH")
    assert shake.param_names == ("l",) and 0.3 < shake.params.min() < shake.params.max() < 1.3


@pytest.mark.parametrize("text, message", [
    ("captures: [{source: 'bvh:x'}]\ncaptured:\n  BOW: {reference: 'wav:bow.wav'}\n",
     r"build.yaml: captured.BOW.reference: expected FORMAT:FILE"),
    ("captured:\n  BOW: {reference: 'bvh:a.bvh', labelled: ['bvh:b.bvh@3-2']}\n",
     r"build.yaml: captured.BOW.labelled\[0\]: the span must end after it starts"),
    ("captured:\n  POINT: {reference: ['bvh:a.bvh', 'wav:b.wav']}\n",
     r"build.yaml: captured.POINT.reference\[1\]: expected FORMAT:FILE"),
    ("captured:\n  POINT: {reference: 'bvh:a.bvh', fill: 'yes'}\n",
     r"build.yaml: captured.POINT.fill: expected true or false"),
    ("captured:\n  POINT: {reference: 'bvh:a.bvh', max_stretch: 0.5}\n",
     r"build.yaml: captured.POINT.max_stretch: expected a number above 1.0"),
    ("max_stretch: 0\ncaptured: {}\n", r"build.yaml: max_stretch: expected a time stretch >= 1"),
])
def test_a_bad_build_specification_names_its_file_and_key(tmp_path, text, message):
    from rmdb_runtime.errors import RmdbError
    from rmdb_runtime.motiondb.build_spec import load_build_spec

    bad = tmp_path / "build.yaml"
    bad.write_text(text)
    with pytest.raises(RmdbError, match=message):
        load_build_spec(bad, tmp_path)


def test_cli_db_info_lists_the_shipped_database():
    r = rmdb("db", "info", str(DB), "--json", "-")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    g = info["gestures"]
    assert g["BOW"]["origin"] == "captures" and g["GAZE"]["examples"] >= 10 and info["rejected"] == {}


def test_synthesis_benchmark_reports_every_gesture():
    from rmdb_runtime.bench.synthesis_bench import run

    r = run(repeats=20)
    assert len(r["gestures"]) == 18
    assert all(g["ms_p50"] > 0 and g["ms_p99_26dof"] > 0 for g in r["gestures"].values())


def test_one_hand_gestures_are_stored_left_handed():
    db = load_database(DB)
    for name in ("POINT", "PUNCH", "SWING", "SHAKE", "BYEBYE", "LOOK_AT_CLOCK"):
        e = db[name]
        arm = [c for c in e.channels if c.endswith(("_l", "_r"))]
        swing = {side: sum(np.ptp(e.frames[:, :, e.channels.index(c)], axis=1).mean()
                           for c in arm if c.endswith(side)) for side in ("_l", "_r")}
        assert arm and swing["_l"] > 3 * swing["_r"], (name, swing)   # the left arm does it
    # the left hand's targets: its own side, reaching at most 0.1 m across the midline
    assert db["POINT"].params[:, 0].min() > -0.11 and db["POINT"].params[:, 0].mean() > 0
