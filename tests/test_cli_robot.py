import json

from conftest import rmdb


def test_robot_info_lists_channels_and_limits():
    r = rmdb("robot", "info", "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["channels"] == 42 and info["model_dof"] == 26
    assert len(info["limits"]) == 42 and info["limits"][0]["name"] == "brow_l"
    text = rmdb("robot", "info").stdout
    assert "42 channels, 26 model DOF" in text and "shoulder_pitch_l" in text


def test_robot_check_reports_collisions_and_limit_violations(tmp_path):
    ok = tmp_path / "ok.yaml"
    ok.write_text("shoulder_pitch_l: 1.0\nelbow_l: 0.5\n")
    r = rmdb("robot", "check", str(ok))
    assert r.returncode == 0 and "ok: no collision" in r.stdout

    bad = tmp_path / "crossed.yaml"
    bad.write_text("pose:\n  shoulder_pitch_l: 1.3\n  shoulder_pitch_r: 1.3\n  shoulder_roll_l: -0.3\n"
                   "  shoulder_roll_r: -0.3\n  shoulder_yaw_l: 0.9\n  shoulder_yaw_r: 0.9\n"
                   "  elbow_l: 1.3\n  elbow_r: 1.3\n  neck_yaw: 2.0\n")
    r = rmdb("robot", "check", str(bad), "--json")
    assert r.returncode == 1
    rep = json.loads(r.stdout)
    assert ["forearm_l", "forearm_r"] in [c["links"] for c in rep["collisions"]]
    assert all(c["fcl_agrees"] for c in rep["collisions"])
    assert rep["limit_violations"][0]["channel"] == "neck_yaw"


def test_robot_check_names_a_bad_key(tmp_path):
    p = tmp_path / "typo.yaml"
    p.write_text("elbo_l: 1.0\n")
    r = rmdb("robot", "check", str(p))
    assert r.returncode == 1 and "typo.yaml: key 'elbo_l': no such channel" in r.stderr
