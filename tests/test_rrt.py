"""The RRT on 2-D grid worlds (thesis Fig. 3.9, 3.12): the planner knows only the space."""

import numpy as np

from rmdb_runtime.motion.planning.rrt import RRTConfig, Space, multi_subtree_rrt


def grid_world(walls):
    """Unit square with axis-aligned wall boxes [(x0, y0, x1, y1)]."""
    def free(q):
        q = np.atleast_2d(q)
        ok = np.ones(len(q), bool)
        for x0, y0, x1, y1 in walls:
            ok &= ~((q[:, 0] >= x0) & (q[:, 0] <= x1) & (q[:, 1] >= y0) & (q[:, 1] <= y1))
        return ok

    def motion(a, b):
        s = np.linspace(0, 1, max(2, int(np.ceil(np.linalg.norm(b - a) / 0.002)) + 1))
        return bool(free(a + s[:, None] * (b - a)).all())

    return Space(np.zeros(2), np.ones(2), free, motion), free


def _check_path(path, space, start, goal):
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    for a, b in zip(path[:-1], path[1:]):
        assert space.motion_valid(a, b)


def test_a_straight_line_that_is_free_needs_no_tree():
    space, _ = grid_world([])
    res = multi_subtree_rrt([0.1, 0.1], [0.3, 0.2], space, RRTConfig(connect=0.5))
    assert res.path.shape == (2, 2) and res.nodes == 4  # roots only: start, goal, 2 random


def test_a_wall_forces_a_detour_that_is_collision_free():
    # a wall across the middle with a gap at the top: the straight line is blocked
    space, free = grid_world([(0.45, 0.0, 0.55, 0.8)])
    start, goal = np.array([0.1, 0.1]), np.array([0.9, 0.1])
    res = multi_subtree_rrt(start, goal, space, RRTConfig(step=0.08, connect=0.15), seed=3)
    assert res.path is not None
    _check_path(res.path, space, start, goal)
    assert res.path[:, 1].max() > 0.8  # went over the wall through the gap
    assert res.areas_tried >= 2  # the limited area around the straight line had no way round


def test_lattice_obstacles_with_several_subtrees():
    walls = [(x, y, x + 0.08, y + 0.08) for x in np.arange(0.1, 0.9, 0.2) for y in np.arange(0.1, 0.9, 0.2)]
    space, _ = grid_world(walls)
    start, goal = np.array([0.02, 0.02]), np.array([0.98, 0.98])
    for n in (1, 2, 4):
        res = multi_subtree_rrt(start, goal, space, RRTConfig(step=0.05, connect=0.1, n_subtrees=max(2, n),
                                                               max_nodes=4000), seed=n)
        assert res.path is not None
        _check_path(res.path, space, start, goal)


def test_no_path_is_reported_as_none():
    space, _ = grid_world([(0.45, 0.0, 0.55, 1.0)])  # a wall with no gap
    res = multi_subtree_rrt([0.1, 0.5], [0.9, 0.5], space, RRTConfig(step=0.1, max_nodes=300, max_widen=1))
    assert res.path is None


def test_same_seed_same_path():
    space, _ = grid_world([(0.45, 0.0, 0.55, 0.8)])
    a = multi_subtree_rrt([0.1, 0.1], [0.9, 0.1], space, RRTConfig(step=0.08, connect=0.15), seed=5)
    b = multi_subtree_rrt([0.1, 0.1], [0.9, 0.1], space, RRTConfig(step=0.08, connect=0.15), seed=5)
    assert np.array_equal(a.path, b.path)
