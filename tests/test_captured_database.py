"""The motion database from real captures (issue 15): what the shipped build took from the
Bandai and MSRC-12 captures, that a captured POINT reaches its target, that a rebuild from
../shared/data matches the shipped arrays, and `rmdb db add-gesture`."""

import json
import re
import shutil

import numpy as np
import pytest
import yaml

from rmdb_runtime.motiondb.store import load_database, load_entry

from conftest import REPO, rmdb

DB = REPO / "database" / "motion"
MIN_CAPTURED_GESTURES = 6
MIN_EXAMPLES = 8
MIN_RIGHT_LABEL_SHARE = 0.8
REBUILD_TOLERANCE_RAD = 1e-3       # the arrays are stored as float32; the rest is the same arithmetic


def _provenance():
    return yaml.safe_load((DB / "provenance.yaml").read_text())


def test_six_shipped_gestures_come_from_captures_found_mostly_with_the_right_label():
    prov = _provenance()
    captured = {n: g for n, g in prov["gestures"].items() if g["source"] == "captures"}
    assert len(captured) >= MIN_CAPTURED_GESTURES, sorted(captured)
    assert {"BOW", "BYEBYE", "BYEBYE_BOTH", "POINT", "PUNCH", "SPREAD_BOTH"} <= set(captured)
    db = load_database(DB)
    for name, g in captured.items():
        assert db[name].origin == "captures"
        assert g["examples_captured"] >= MIN_EXAMPLES, (name, g["examples_captured"])
        assert g["right_label_share"] >= MIN_RIGHT_LABEL_SHARE, (name, g["found_spans_with_the_right_label"])
        assert set(g["rejected"]) == {"retargeting_error", "velocity", "self_collision"}
    # both capture systems feed one database: some examples are Bandai BVH, some MSRC-12 Kinect
    sources = [s for name in captured for s in db[name].sources]
    assert any(".bvh@" in s for s in sources) and any(".csv@" in s for s in sources)
    # provenance: every capture file an example came from has its content hash, and the build's code
    hashes = prov["source_files_sha256"]
    for name in captured:
        for s in db[name].sources:
            if not s.startswith("blend of"):
                assert s.split("@")[0] in hashes and len(hashes[s.split("@")[0]]) == 64
    assert {"numpy", "scipy", "numba", "code_commit"} <= set(prov["built_with"])


def test_one_hand_captured_gestures_are_left_handed_and_hand_gestures_say_how_much_is_captured():
    db = load_database(DB)
    prov = _provenance()["gestures"]
    for name in ("BYEBYE", "POINT", "PUNCH"):
        assert not any(c.endswith("_r") for c in db[name].channels), name     # mirrored onto the left arm
    for name in ("POINT", "PUNCH"):
        g = prov[name]
        assert 0.0 <= g["coverage_captured_share"] <= 1.0
        e = db[name]
        fills = [s for s in e.sources if s.startswith("blend of the captured examples")]
        assert len(fills) == g["filled_blends"] and e.n_examples == g["examples_captured"] + len(fills)


def test_a_captured_point_reaches_its_target_with_the_correction_and_comes_near_without(robot):
    from rmdb_runtime.motiondb.library import GestureLibrary
    from rmdb_runtime.motiondb.gesture import SynthesisOptions
    from rmdb_runtime.robot.kinematics import marker

    target = np.array([0.2, 0.55, 0.4])                   # the middle of thesis 4.2.1's area
    err = {}
    for corrected in (True, False):
        lib = GestureLibrary(robot, REPO / "database" / "gestures", 30.0, DB,
                             SynthesisOptions(correction=frozenset({"POINT"}) if corrected else frozenset()))
        g = lib.gestures["POINT"]
        assert g.entry.origin == "captures"
        tr = lib.synthesize("POINT", dict(zip("xyz", target)))
        q = robot.full_frames(tr.channels, tr.positions[tr.key_frames[0]][None])
        err[corrected] = float(np.linalg.norm(marker(robot, q, "hand_l")[0] - target))
    assert err[True] <= 0.01 and err[False] <= 0.1, err


@pytest.fixture(scope="module")
def capture_search(shared_data):
    from rmdb_runtime.motiondb.build_captured import capture_search as search
    from rmdb_runtime.motiondb.build_spec import load_build_spec

    spec = load_build_spec(REPO / "database" / "build.yaml", shared_data, REPO / "database" / "gestures")
    return spec, search(spec)


@pytest.mark.data
def test_rebuilding_a_captured_gesture_from_the_shared_data_matches_the_shipped_arrays(robot, capture_search):
    from rmdb_runtime.motiondb.build import build_captured
    from rmdb_runtime.motiondb.library import GestureLibrary
    from rmdb_runtime.robot.collision import SelfCollisionChecker

    spec, search = capture_search
    lib = GestureLibrary(robot, REPO / "database" / "gestures", 30.0)
    entries, prov, hashes, _skipped, _rejected = build_captured(
        robot, spec, lib, lambda m: None, SelfCollisionChecker(robot), only={"BYEBYE_BOTH"}, search=search)
    shipped = load_entry(DB / "BYEBYE_BOTH.npz", robot)
    (rebuilt,) = entries
    assert rebuilt.sources == shipped.sources and rebuilt.key_frame == shipped.key_frame
    assert np.abs(rebuilt.frames - shipped.frames).max() <= REBUILD_TOLERANCE_RAD
    shipped_hashes = _provenance()["source_files_sha256"]
    assert all(shipped_hashes[f] == h for f, h in hashes.items())      # the same capture files


@pytest.mark.data
def test_found_spans_the_robot_cannot_follow_are_rejected_and_listed(robot, capture_search, shared_data):
    from rmdb_runtime.motiondb.build import build_captured, colliding_examples
    from rmdb_runtime.motiondb.build_spec import Clip
    from rmdb_runtime.robot.collision import SelfCollisionChecker

    spec, search = capture_search
    # a labelled clip the robot cannot follow: set 1's "active" bye, the hand waved high over the
    # head beyond the arm's limits (retargeting error ~0.1 m even on one IK branch; set 2's overhead
    # waves, rejected before the branch-continuous IK, are followed now)
    overhead = shared_data / "bandai" / "set1" / "dataset-1_bye_active_001.bvh"
    spec.captured["BYEBYE_BOTH"].labelled = [Clip("bvh", overhead, 0.77, 4.50)]
    checker = SelfCollisionChecker(robot)
    entries, prov, _h, _s, rejected = build_captured(robot, spec, None, lambda m: None, checker,
                                                     only={"BYEBYE_BOTH"}, search=search)
    (wave,) = entries
    assert not colliding_examples(robot, checker, robot.indices(wave.channels), wave.frames).any()
    assert any(r["span"].startswith(f"bandai/set1/{overhead.name}") for r in rejected)
    assert all(r["reason"] in ("retargeting_error", "velocity", "self_collision") for r in rejected)
    assert wave.n_examples >= 10 and not any("(labelled)" in s for s in wave.sources)


@pytest.mark.data
def test_add_gesture_writes_its_declaration_builds_it_and_db_info_shows_it(tmp_path, shared_data):
    gestures = tmp_path / "gestures"
    shutil.copytree(REPO / "database" / "gestures", gestures)
    db = tmp_path / "motion"
    shutil.copytree(DB, db)
    data = tmp_path / "data"                   # a small capture set: set 2's two-hand clips (raises
    small = data / "bandai" / "set2"           # and waves), so the search has others to tell apart
    small.mkdir(parents=True)
    for f in (shared_data / "bandai" / "set2").glob("dataset-2_*-both-hands_*.bvh"):
        shutil.copy(f, small / f.name)
    spec = tmp_path / "build.yaml"
    spec.write_text("captures:\n  - {source: 'bvh:bandai/set2'}\ncaptured: {}\n")
    ref = small / "dataset-2_raise-up-both-hands_normal_001.bvh"
    r = rmdb("db", "add-gesture", "RAISE_BOTH", "--reference", f"bvh:{ref}@0.5-1.5", "--examples", "4",
             "--label", "raise-up-both-hands", "--data", str(data), "--config", str(spec),
             "--gestures", str(gestures), "--db", str(db), "--json", "-", timeout=600)
    assert r.returncode == 0, r.stderr
    decl = yaml.safe_load((gestures / "RAISE_BOTH.yaml").read_text())
    assert decl["captured"]["reference"] == "bvh:bandai/set2/dataset-2_raise-up-both-hands_normal_001.bvh@0.5-1.5"
    info = json.loads(rmdb("db", "info", str(db), "--json", "-").stdout)
    g = info["gestures"]["RAISE_BOTH"]
    assert g["origin"] == "captures" and g["examples"] == 4 and "found_spans_with_the_right_label" in g
    assert info["gestures"]["GAZE"]["origin"] == "authored"            # the rest of the database is kept
    again = rmdb("db", "add-gesture", "RAISE_BOTH", "--reference", f"bvh:{ref}", "--no-build",
                 "--gestures", str(gestures))
    assert again.returncode != 0 and "declared already" in again.stderr


def test_a_bad_captured_declaration_in_a_gesture_file_names_its_file_and_key(tmp_path):
    """The build file's own bad declarations are in tests/test_database.py."""
    from rmdb_runtime.errors import RmdbError
    from rmdb_runtime.motiondb.build_spec import load_build_spec

    bad = tmp_path / "build.yaml"
    gdir = tmp_path / "gestures"
    gdir.mkdir()
    (gdir / "WAVE.yaml").write_text("name: WAVE\ncaptured: {reference: 'bvh:w.bvh', examples: 0}\n")
    bad.write_text("captured: {}\n")
    with pytest.raises(RmdbError, match=r"WAVE.yaml: captured.examples: expected a positive integer"):
        load_build_spec(bad, tmp_path, gdir)


def test_chain_forward_kinematics_equals_the_full_model(robot):
    from rmdb_runtime.motion.retarget import chain_marker_positions
    from rmdb_runtime.robot.kinematics import marker_positions

    q = np.random.default_rng(0).uniform(robot.lower, robot.upper, (64, len(robot.channels)))
    cols = tuple(range(len(robot.markers)))
    assert np.abs(chain_marker_positions(robot, q, cols) - marker_positions(robot, q)).max() < 1e-12


def test_the_captured_bow_plays_clear_of_the_thighs_at_every_amplitude_in_its_range(robot):
    from rmdb_runtime.motiondb.library import GestureLibrary
    from rmdb_runtime.robot.collision import SelfCollisionChecker

    lib = GestureLibrary(robot, REPO / "database" / "gestures", 30.0, database=DB,
                         checker=SelfCollisionChecker(robot))
    bow = lib.info("BOW")["parameters"]["amplitude"]
    depth = []
    for amplitude in np.linspace(bow["min"], bow["max"], 7):
        traj = lib.synthesize("BOW", {"amplitude": float(amplitude)})
        torso = traj.positions[:, list(traj.channels).index(robot.indices(["torso_pitch"])[0])]
        depth.append(float(np.ptp(torso)))
    assert lib.fallbacks == 0                       # the captured bow itself, never the keyframes
    assert depth == sorted(depth) and depth[-1] > 2 * depth[0]   # the amplitude still deepens it


def test_a_bad_amplitude_channels_names_the_gesture_file_and_key(tmp_path, robot):
    from rmdb_runtime.errors import GestureError
    from rmdb_runtime.motion.keyframes import load_keyframe_gesture

    text = (REPO / "database" / "gestures" / "BOW.yaml").read_text()
    bad = tmp_path / "BOW.yaml"
    bad.write_text(text.replace("amplitude_channels: [torso_, neck_]", "amplitude_channels: torso_"))
    with pytest.raises(GestureError, match=r"BOW.yaml: database.amplitude_channels: expected a list"):
        load_keyframe_gesture(bad, robot)


BOW = "bandai/set1/dataset-1_bow_active_001.bvh"     # ~4.2 s at 30 Hz


@pytest.mark.data
@pytest.mark.parametrize("span, message", [
    ("@5000-5001", "ends after the clip"),
    ("@1.0-1.01", "fewer than 2 frames"),
    ("@a-b", "bad span 'a-b': expected START-END in seconds, finite, START >= 0"),
    ("@-1-2", "bad span '-1-2'"),
    ("@0.5", "bad span '0.5'"),
    ("@nan-inf", "bad span 'nan-inf'"),
])
def test_add_gesture_refuses_a_bad_span_before_writing_anything(tmp_path, shared_data, span, message):
    from rmdb_runtime.errors import RmdbError
    from rmdb_runtime.motiondb.declare import write_captured_gesture

    ref = f"bvh:{shared_data / BOW}{span}"
    with pytest.raises(RmdbError, match=re.escape(message)) as err:
        write_captured_gesture(tmp_path, "BOW_AGAIN", [ref], 4, shared_data)
    assert ref in str(err.value) and not list(tmp_path.iterdir())


def _add_gesture(capsys, *argv):
    """`rmdb db add-gesture ...` in-process (a subprocess per case would cost seconds each)."""
    from rmdb_runtime.cli import main

    rc = main(["db", "add-gesture", *argv])
    return rc, capsys.readouterr().err


@pytest.mark.data
def test_add_gesture_no_build_still_checks_the_reference(tmp_path, shared_data, capsys):
    text = tmp_path / "notes.bvh"
    text.write_text("not a capture\n")
    gestures = tmp_path / "gestures"
    gestures.mkdir()
    rc, err = _add_gesture(capsys, "NOTES", "--reference", f"bvh:{text}", "--no-build", "--gestures", str(gestures))
    assert rc != 0 and "not a readable bvh capture" in err and not list(gestures.iterdir())
    rc, err = _add_gesture(capsys, "BOW2", "--reference", f"bvh:{shared_data / BOW}@5000-5001", "--no-build",
                           "--gestures", str(gestures))
    assert rc != 0 and "ends after the clip" in err and not list(gestures.iterdir())
    (gestures / "BOW2.yaml").write_text("name: BOW2\n")         # the reference is checked first
    rc, err = _add_gesture(capsys, "BOW2", "--reference", f"bvh:{shared_data / BOW}@a-b", "--no-build",
                           "--gestures", str(gestures))
    assert rc != 0 and "bad span 'a-b'" in err and "declared already" not in err


@pytest.mark.data
def test_add_gesture_whose_build_fails_leaves_no_declaration(tmp_path, shared_data, capsys):
    gestures = tmp_path / "gestures"
    gestures.mkdir()
    spec = tmp_path / "build.yaml"
    spec.write_text("bogus: 1\n")                           # the build refuses its specification
    rc, err = _add_gesture(capsys, "BOW2", "--reference", f"bvh:{shared_data / BOW}@0.5-2.0",
                           "--config", str(spec), "--data", str(shared_data), "--gestures", str(gestures),
                           "--db", str(tmp_path / "motion"))
    assert rc != 0 and "build failed: removed" in err
    assert not list(gestures.iterdir())
