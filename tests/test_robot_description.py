import numpy as np
import pytest

from rmdb_runtime.errors import DescriptionError
from rmdb_runtime.robot import load_description


def test_channels_follow_table_3_1(robot):
    assert robot.n_channels == 42
    counts = {p: robot.part_indices(p).size for p in
              ("face", "neck", "torso", "arm_l", "arm_r", "hand_l", "hand_r")}
    assert counts == {"face": 13, "neck": 4, "torso": 3, "arm_l": 9, "arm_r": 9, "hand_l": 2, "hand_r": 2}


def test_physical_model_has_26_dof_as_in_table_3_1(robot):
    model = robot.model_channels
    assert model.size == 26 and np.unique(model).size == 26
    parts = [robot.channels[i].part for i in model]
    assert parts.count("neck") == 2 and parts.count("torso") == 2
    assert parts.count("arm_l") == parts.count("arm_r") == 9
    assert parts.count("hand_l") == parts.count("hand_r") == 2
    assert all(robot.channels[i].part != "face" for i in model)


def test_limits_are_ordered_and_neutral_within(robot):
    assert np.all(robot.lower < robot.upper)
    assert np.all((robot.lower <= robot.neutral) & (robot.neutral <= robot.upper))
    assert np.all(robot.velocity_limit > 0)


def test_every_link_has_one_capsule_and_allowed_pairs_name_links(robot):
    names = [c.name for c in robot.links]
    assert len(names) == len(set(names))
    for pair in robot.allowed_pairs:
        assert pair <= set(names)


def _broken(tmp_path, text):
    p = tmp_path / "robot.yaml"
    p.write_text(text)
    return p


def test_bad_description_names_file_and_key(tmp_path, robot):
    src = robot.path.read_text()
    p = _broken(tmp_path, src.replace("velocity: 3.0, neutral: 0.15}", "velocity: -1, neutral: 0.15}", 1))
    with pytest.raises(DescriptionError, match=r"robot.yaml: channels\[\d+\].velocity"):
        load_description(p)
    p = _broken(tmp_path, src.replace("joint: elbow_l,", "joint: elbo_l,"))
    with pytest.raises(DescriptionError, match=r"model.frames\[\d+\].joint: no channel named 'elbo_l'"):
        load_description(p)
    p = _broken(tmp_path, "channels: [unclosed")
    with pytest.raises(DescriptionError, match="not valid YAML"):
        load_description(p)
