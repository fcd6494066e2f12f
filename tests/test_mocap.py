"""Mocap readers, skeleton mappings, resampling and the registration of appendix A."""

import shutil

import numpy as np
import pytest

from rmdb_runtime.errors import MocapError
from rmdb_runtime.motion.classify.evaluation import load_msrc12
from rmdb_runtime.motion.classify.features import motion_features
from rmdb_runtime.motion.mocap import load_capture, load_directory
from rmdb_runtime.motion.mocap.load import LoadOptions
from rmdb_runtime.motion.mocap.marker_sequence import fill_gaps, resample
from rmdb_runtime.motion.mocap.registration import TopViewTransform, register_top_view

BOW = "bandai/set1/dataset-1_bow_normal_001.bvh"
KINECT = "msrc12/P1_2_10A_p04.csv"

MVN_CHAIN = [  # name, parent, offset (cm): a minimal Xsens MVN upper body
    ("Hips", None, (0, 95, 0)), ("Chest", "Hips", (0, 10, 0)), ("Chest2", "Chest", (0, 10, 0)),
    ("Chest3", "Chest2", (0, 10, 0)), ("Chest4", "Chest3", (0, 10, 0)), ("Neck", "Chest4", (0, 12, 0)),
    ("Head", "Neck", (0, 10, 0)),
    ("LeftShoulder", "Chest4", (18, 8, 0)), ("LeftElbow", "LeftShoulder", (28, 0, 0)),
    ("LeftWrist", "LeftElbow", (25, 0, 0)),
    ("RightShoulder", "Chest4", (-18, 8, 0)), ("RightElbow", "RightShoulder", (-28, 0, 0)),
    ("RightWrist", "RightElbow", (-25, 0, 0)),
]


def write_mvn_bvh(path, frames, frame_time=1 / 60, elbow_deg=None):
    """A BVH with MVN joint names: root position + ZXY rotations on every joint."""
    children = {}
    for name, parent, off in MVN_CHAIN:
        children.setdefault(parent, []).append((name, off))
    order = []
    lines = ["HIERARCHY"]

    def emit(name, off, depth, root):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if root else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {off[0]} {off[1]} {off[2]}")
        ch = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if root else "3 Zrotation Xrotation Yrotation"
        lines.append(f"{pad}  CHANNELS {ch}")
        order.append((name, root))
        kids = children.get(name, [])
        for kid, koff in kids:
            emit(kid, koff, depth + 1, False)
        if not kids:
            lines.append(f"{pad}  End Site")
            lines.append(pad + "  {")
            lines.append(f"{pad}    OFFSET {8 if 'Left' in name else -8 if 'Right' in name else 0} 0 0")
            lines.append(pad + "  }")
        lines.append(pad + "}")

    emit("Hips", (0, 0, 0), 0, True)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time:.8f}"]
    for t in range(frames):
        row = []
        for name, root in order:
            if root:
                row += [0.0, 95.0, 0.0]
            z = 0.0
            if elbow_deg is not None and name == "LeftElbow":
                z = elbow_deg(t * frame_time)
            row += [z, 0.0, 0.0]
        lines.append(" ".join(f"{v:.5f}" for v in row))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.data
def test_bvh_reader_gives_a_registered_upright_subject_at_30_hz(shared_data):
    seq = load_capture(shared_data / BOW)
    assert seq.rate_hz == 30.0 and seq.skeleton == "bandai-bvh"
    head = seq.positions_m[:, seq.index("Head")]
    hips = seq.positions_m[:, seq.index("Hips")]
    assert np.all(head[:, 1] - hips[:, 1] > 0.3)                  # head well above the hips, metres
    left = seq.positions_m[0, seq.index("UpperArm_L")]
    right = seq.positions_m[0, seq.index("UpperArm_R")]
    assert left[0] > 0.05 and right[0] < -0.05                      # +x is the subject's left
    # the bow: the head goes forward (+z) and down, then comes back
    assert head[:, 2].max() - head[0, 2] > 0.15 and head[:, 1].min() < head[0, 1] - 0.08


def test_bvh_at_60_hz_is_resampled_to_30_hz_and_mvn_mapping_is_recognised(tmp_path):
    path = write_mvn_bvh(tmp_path / "mvn.bvh", frames=121, elbow_deg=lambda t: 40 * np.sin(2 * np.pi * t))
    seq = load_capture(path)
    assert seq.skeleton == "xsens-mvn-bvh"
    assert seq.n_frames == 61 and seq.rate_hz == 30.0
    wrist = seq.positions_m[:, seq.index("LeftWrist")]
    assert np.ptp(wrist[:, 1]) > 0.2                               # the elbow swing moves the wrist


@pytest.mark.data
@pytest.mark.parametrize("damage, line_hint", [
    ("truncate", "truncated"), ("columns", "values, the hierarchy needs"), ("nan", "NaN"), ("empty", "empty"),
])
def test_malformed_bvh_names_file_and_line(shared_data, tmp_path, damage, line_hint):
    lines = (shared_data / BOW).read_text().splitlines()
    motion = lines.index("MOTION")
    bad = tmp_path / f"{damage}.bvh"
    if damage == "truncate":
        bad.write_text("\n".join(lines[:-20]) + "\n")
    elif damage == "columns":
        lines[motion + 10] = lines[motion + 10] + " 1.0"
        bad.write_text("\n".join(lines))
    elif damage == "nan":
        parts = lines[motion + 7].split()
        parts[3] = "nan"
        lines[motion + 7] = " ".join(parts)
        bad.write_text("\n".join(lines))
    else:
        bad.write_text("")
    with pytest.raises(MocapError) as err:
        load_capture(bad)
    msg = str(err.value)
    assert str(bad) in msg and line_hint in msg
    if damage == "columns":
        assert f":{motion + 11}:" in msg
    if damage == "nan":
        assert f":{motion + 8}:" in msg


@pytest.mark.data
def test_kinect_rows_of_zeros_are_untracked_not_motion(shared_data):
    raw = np.loadtxt(shared_data / KINECT)
    zero_rows = int((np.abs(raw[:, 1:]).sum(axis=1) == 0).sum())
    assert zero_rows > 0                                            # the file starts untracked
    seq = load_capture(shared_data / KINECT)
    tracked = seq.tracked()
    assert not tracked[0] and tracked.sum() > 0.9 * seq.n_frames
    f, valid = motion_features(seq)
    assert not valid[0] and np.isnan(f[0]).all()
    assert np.isfinite(f[valid]).all()
    # no velocity spike where tracking starts: the first valid spectra are like the rest
    first = np.flatnonzero(valid)[0]
    assert f[first, :120].max() < np.nanpercentile(f[valid, :120], 99.9) + 1e-9


def test_kinect_csv_with_a_wrong_column_count_names_the_line(tmp_path):
    good = " ".join(["1000"] + ["0.1"] * 80)
    bad = tmp_path / "bad.csv"
    bad.write_text(good + "\n" + good.replace("1000", "2000") + "\n" + "3000 0.1 0.2\n")
    with pytest.raises(MocapError, match=r"bad\.csv:3: 3 columns"):
        load_capture(bad)


@pytest.mark.data
def test_directory_build_skips_malformed_files_and_lists_them(shared_data, tmp_path):
    shutil.copy(shared_data / BOW, tmp_path / "good.bvh")
    (tmp_path / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    (tmp_path / "empty.bvh").write_text("")
    out = load_directory(tmp_path, "bvh")
    assert [s.source for s in out.sequences] == [str(tmp_path / "good.bvh")]
    assert sorted(f for f, _ in out.skipped) == [str(tmp_path / "broken.bvh"), str(tmp_path / "empty.bvh")]


@pytest.mark.data
def test_c3d_capture_reads_like_the_kinect_csv_it_was_written_from(shared_data, tmp_path):
    c3d = pytest.importorskip("c3d")
    from rmdb_runtime.motion.mocap.kinect_csv import read_kinect_csv
    from rmdb_runtime.motion.mocap.skeleton_map import load_skeleton_map

    mapping = load_skeleton_map("msrc12-kinect")
    data = read_kinect_csv(shared_data / KINECT, len(mapping.columns))
    joints = data.joints_m[np.isfinite(data.joints_m).all(axis=(1, 2))][:200]
    writer = c3d.Writer(point_rate=30.0, point_units="mm  ")
    for frame in joints:
        pts = np.zeros((len(mapping.columns), 5), dtype=np.float32)
        pts[:, :3] = frame * 1000.0
        writer.add_frames([(pts, np.zeros((0, 0), dtype=np.float32))])
    writer.set_point_labels(list(mapping.columns))
    path = tmp_path / "kinect.c3d"
    with open(path, "wb") as fh:
        writer.write(fh)
    from_c3d = load_capture(path, opts=LoadOptions(register=False))
    assert from_c3d.skeleton == "msrc12-kinect" and from_c3d.n_frames == 200
    expected = mapping.to_subject_frame(joints[:, [mapping.columns.index(m) for m in mapping.markers]])
    assert np.allclose(from_c3d.positions_m, expected, atol=2e-3)


def test_registration_recovers_a_known_turn_and_shift(robot):
    from rmdb_runtime.motion.mocap.load import robot_markers

    rm = robot_markers()
    names = ["pelvis", "neck", "head", "shoulder_l", "shoulder_r"]
    robot_pts = np.array([rm[n] for n in names])
    truth = TopViewTransform(0.7, np.array([0.3, -0.2, -1.1]), 0.0)
    # human markers = inverse of the truth applied to the robot markers
    c, s = np.cos(-0.7), np.sin(-0.7)
    shifted = robot_pts - truth.offset_m
    human = np.stack([c * shifted[:, 0] + s * shifted[:, 2], shifted[:, 1], -s * shifted[:, 0] + c * shifted[:, 2]], 1)
    t = register_top_view(robot_pts, human, np.array([1, 2, 1, 2, 2.0]))
    assert t.theta_rad == pytest.approx(0.7, abs=1e-9)
    assert np.allclose(t.offset_m, truth.offset_m, atol=1e-9)
    assert t.dissimilarity_m < 1e-9
    assert np.allclose(t.apply(human), robot_pts, atol=1e-9)


@pytest.mark.data
def test_a_capture_far_from_the_robot_shape_is_rejected(shared_data):
    with pytest.raises(MocapError, match="dissimilarity .* exceeds"):
        load_capture(shared_data / BOW, opts=LoadOptions(max_dissimilarity_m=0.01))


def test_short_gaps_are_interpolated_and_long_ones_stay_masked():
    p = np.zeros((100, 1, 3))
    p[:, 0, 0] = np.arange(100.0)
    p[10:13] = np.nan          # 3 frames: filled
    p[40:80] = np.nan          # 40 frames: masked
    out = fill_gaps(p, 30.0, max_gap_s=0.5)
    assert np.allclose(out[10:13, 0, 0], [10, 11, 12])
    assert np.isnan(out[40:80]).all()
    assert resample(out, 30.0, 15.0).shape[0] == 50


def test_tagstreams_pair_case_insensitively(tmp_path):
    row = " ".join(["1000000"] + ["0.1 0.5 2.0 1"] * 20)
    rows = [row.replace("1000000", str(1000000 + 33333 * k), 1) for k in range(90)]
    (tmp_path / "P1_1_1_p01.csv").write_text("\n".join(rows) + "\n")
    tick = (1000000 + 1500000) * 49875 // 1000
    (tmp_path / "p1_1_1_P01.tagstream").write_text(f"XQPCTick;Tag\n{tick};G1 lift outstretched arms\n")
    recs, skipped = load_msrc12(tmp_path, opts=LoadOptions(register=False))
    assert not skipped and len(recs) == 1
    assert recs[0].gesture == "G1" and recs[0].person == "p01"
    assert abs(int(recs[0].tags[0]) - 45) <= 1                       # 1.5 s after the first row


def _write_c3d(path, n_frames, n_points=4):
    c3d = pytest.importorskip("c3d")
    writer = c3d.Writer(point_rate=30.0, point_units="mm  ")
    t = np.arange(n_frames) / 30.0
    for k in range(n_frames):
        pts = np.zeros((n_points, 5), dtype=np.float32)
        pts[:, 0] = 100.0 * np.arange(n_points) + 50.0 * np.sin(t[k])
        pts[:, 2] = 1000.0
        writer.add_frames([(pts, np.zeros((0, 0), dtype=np.float32))])
    writer.set_point_labels([f"M{k}" for k in range(n_points)])
    with open(path, "wb") as fh:
        writer.write(fh)


@pytest.mark.parametrize("cut", [lambda n: n // 3, lambda n: int(0.9 * n), lambda n: n - 600])
def test_a_truncated_c3d_is_refused_naming_the_file_and_the_frames_found_and_declared(tmp_path, cut):
    from rmdb_runtime.motion.mocap.c3d_file import read_c3d

    whole = tmp_path / "whole.c3d"
    _write_c3d(whole, 938)
    assert read_c3d(whole)[1].shape[0] == 938
    data = whole.read_bytes()
    cut_path = tmp_path / "cut.c3d"
    cut_path.write_bytes(data[:cut(len(data))])
    with pytest.raises(MocapError, match=r"cut\.c3d: truncated: \d+ of the 938 frames its header declares"):
        read_c3d(cut_path)


@pytest.mark.data
def test_kinect_csv_fast_parser_reads_what_the_checked_one_reads_and_faults_still_name_the_line(shared_data, tmp_path):
    from rmdb_runtime.motion.mocap import kinect_csv

    text = (shared_data / KINECT).read_text()
    n_cols = 1 + kinect_csv.VALUES_PER_JOINT * 20
    fast = kinect_csv._parse_fast(shared_data / KINECT, n_cols)
    checked = kinect_csv._parse_checked(shared_data / KINECT, 20, n_cols)
    assert fast is not None and np.array_equal(fast, checked)          # every value, bit for bit
    lines = text.splitlines()
    for k, (fault, message) in enumerate([("0.1x", r"'0\.1x' is not a number"), ("nan", "NaN or infinite")]):
        bad = tmp_path / f"bad{k}.csv"
        parts = lines[4].split()
        bad.write_text("\n".join(lines[:4] + [" ".join(parts[:-1] + [fault])] + lines[5:]) + "\n")
        assert kinect_csv._parse_fast(bad, n_cols) is None
        with pytest.raises(MocapError, match=rf"bad{k}\.csv:5: {message}"):
            load_capture(bad)


def test_a_skeleton_mapping_is_parsed_once_and_again_when_its_file_changes(tmp_path):
    from rmdb_runtime.motion.mocap.skeleton_map import SKELETON_DIR, load_skeleton_map

    path = tmp_path / "mine.yaml"
    shutil.copy(SKELETON_DIR / "msrc12-kinect.yaml", path)
    first = load_skeleton_map(path)
    assert load_skeleton_map(path) is first                       # the cached parse
    with pytest.raises(ValueError):
        first.axis_sign[0] = 5.0                                  # shared, so read-only
    assert first.unit_m == 1.0
    path.write_text(path.read_text().replace("unit_m: 1.0", "unit_m: 0.25"))    # another size: a new version
    changed = load_skeleton_map(path)
    assert changed is not first and changed.unit_m == 0.25
