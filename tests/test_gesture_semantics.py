"""What the motion database measures for a gesture is declared in its file (`database:` key),
not keyed by gesture name in code; and optional packages fail with the extra to install."""

import pytest

from rmdb_runtime.errors import GestureError
from rmdb_runtime.extras import MissingExtra, require
from rmdb_runtime.motion.keyframes import load_keyframe_gesture

GESTURES = __import__("pathlib").Path(__file__).resolve().parents[1] / "database" / "gestures"


def test_shipped_gesture_files_declare_what_the_database_measures(robot):
    point = load_keyframe_gesture(GESTURES / "POINT.yaml", robot).database
    assert point.examples == "hand_grid" and point.key_pose_correction
    assert point.parameter_names == ("x", "y", "z", "face_phi", "face_theta")
    assert load_keyframe_gesture(GESTURES / "GAZE.yaml", robot).database.parameter_names == ("phi", "theta")
    assert load_keyframe_gesture(GESTURES / "SHAKE_BOTH.yaml", robot).database.parameter_names == ("l",)
    bow = load_keyframe_gesture(GESTURES / "BOW.yaml", robot).database
    assert bow.measure == () and not bow.key_pose_correction


@pytest.mark.parametrize("block, complaint", [
    ("database: {measure: {elbow: [a]}}", "unknown quantity 'elbow'"),
    ("database: {measure: {hand_l: [x, y]}}", "expected 3 parameter names"),
    ("database: {examples: spiral}", "database.examples"),
    ("database: {key_pose_correction: 1}", "expected true or false"),
])
def test_a_bad_database_declaration_names_the_file_and_key(robot, tmp_path, block, complaint):
    src = (GESTURES / "PUNCH.yaml").read_text()
    start = src.index("database:")
    end = src.index("parameters:")
    bad = tmp_path / "PUNCH.yaml"
    bad.write_text(src[:start] + block + "\n" + src[end:])
    with pytest.raises(GestureError, match=complaint) as err:
        load_keyframe_gesture(bad, robot)
    assert str(bad) in str(err.value)


def test_a_missing_optional_package_names_the_extra_that_installs_it():
    with pytest.raises(MissingExtra, match=r"rmdb-runtime\[camera\]"):
        require("cv2.no_such_submodule_here", "the camera")
    with pytest.raises(ImportError):     # fallbacks that catch ImportError keep working
        require("vosk_not_installed_anywhere")
