import numpy as np

from conftest import random_poses


def test_neutral_and_example_poses_are_free(robot, checker):
    assert not checker.collides(robot.neutral)
    assert not checker.fcl_collides(robot.neutral)
    assert len(robot.example_poses) >= 4
    for name, q in robot.example_poses.items():
        assert not checker.collides(q), (name, checker.contacts(q))
        assert not checker.fcl_collides(q), name


def test_crossed_arms_and_hand_in_chest_collide(robot, checker):
    crossed = robot.collision_poses["forearms_crossed"]
    assert checker.collides(crossed) and checker.fcl_collides(crossed)
    assert ("forearm_l", "forearm_r") in {(c.link_a, c.link_b) for c in checker.contacts(crossed)}
    assert checker.collides(robot.collision_poses["hand_in_chest"])


def test_fast_path_agrees_with_fcl_on_thousands_of_random_poses(robot, checker):
    q = random_poses(robot, 3000, seed=11)
    fast = checker.collides_batch(q)
    ref = np.array([checker.fcl_collides(p) for p in q])
    # random poses within limits collide often enough for the comparison to mean something
    assert 0.05 < ref.mean() < 0.5
    # a pose whose closest pair is within 1e-6 m of touching may go either way in floating point
    margin = np.array([np.min(np.abs(checker.clearances(p))) for p in q[fast != ref]])
    assert np.all(margin < 1e-6), f"{np.count_nonzero(fast != ref)} disagreements"


def test_adjacent_links_are_excluded_but_others_checked(robot, checker):
    names = checker.link_names
    checked = {frozenset((names[i], names[j])) for i, j in checker.pairs}
    assert frozenset(("upper_arm_l", "forearm_l")) not in checked
    assert frozenset(("forearm_l", "forearm_r")) in checked
    assert frozenset(("head", "palm_r")) in checked
    assert not checked & robot.allowed_pairs


def test_segment_check_finds_a_collision_between_free_end_points(robot, checker):
    # pairs of random free poses whose straight joint-space path passes through a collision
    q = random_poses(robot, 4000, seed=21)
    free = q[~checker.collides_batch(q)]
    s = np.linspace(0.0, 1.0, 400)
    found = 0
    for q0, q1 in zip(free[0::2], free[1::2]):
        path = q0 + s[:, None] * (q1 - q0)
        truth = checker.collides_batch(path)
        hit = checker.segment_collides(q0, q1, tolerance_m=0.005)
        if truth.any():
            found += 1
            assert hit is not None and 0.0 < hit < 1.0
            assert checker.collides(q0 + hit * (q1 - q0))
        if found >= 20:
            break
    assert found >= 20
    assert checker.segment_collides(robot.neutral, robot.example_poses["arms_raised"]) is None


def test_segment_sampling_is_dense_enough_for_the_tolerance(robot, checker):
    q0, q1 = robot.neutral, robot.example_poses["spread_both"]
    n = checker.segment_steps(q0, q1, 0.01)
    s = np.linspace(0, 1, n + 1)
    seg = np.stack([checker.segments(q0 + si * (q1 - q0)) for si in s])
    moved = np.linalg.norm(np.diff(seg, axis=0), axis=-1).max()
    assert moved <= 0.01 + 1e-9


def test_a_trajectory_check_stops_at_its_first_colliding_pose(robot, checker):
    q = random_poses(robot, 400, seed=12)
    hits = np.flatnonzero(checker.collides_batch(q))
    assert hits.size and checker.first_colliding(q) == hits[0]
    assert checker.first_colliding(np.concatenate([robot.neutral[None], q[:hits[0]]])) == -1
    free = np.flatnonzero(~checker.collides_batch(q))
    assert checker.first_free(q) == free[0] and checker.first_free(q[hits[:3]]) == -1
