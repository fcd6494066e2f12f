"""DTW alignment of gesture examples."""

import numpy as np

from rmdb_runtime.motion.dtw import dtw_path, warp_to


def _stroke(n, t_peak):
    t = np.linspace(0, 1, n)
    return np.stack([np.exp(-((t - t_peak) / 0.1) ** 2), np.sin(np.pi * t)], axis=1)


def test_dtw_aligns_a_time_shifted_copy_onto_its_reference():
    ref = _stroke(60, 0.4)
    late = _stroke(80, 0.6)                          # slower and later
    path, cost = dtw_path(ref, late)
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [59, 79]
    assert np.all(np.diff(path, axis=0) >= 0)
    warped = warp_to(ref, late)
    assert warped.shape == ref.shape
    assert np.argmax(warped[:, 0]) == np.argmax(ref[:, 0])     # peaks line up
    assert np.abs(warped - ref).mean() < np.abs(late[np.linspace(0, 79, 60).astype(int)] - ref).mean()


def test_dtw_of_identical_sequences_is_the_diagonal_at_zero_cost():
    a = _stroke(30, 0.5)
    path, cost = dtw_path(a, a)
    assert cost == 0.0 and np.array_equal(path[:, 0], path[:, 1])
