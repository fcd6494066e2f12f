"""Synthetic marker recordings shared by the retrieval tests (tests/test_classification.py,
tests/test_retrieval_index.py): six markers, three body parts, a hand that waves on cue."""

import numpy as np

from rmdb_runtime.motion.mocap import MarkerSequence

RATE_HZ = 30.0
WAVE_HALF_FRAMES = 30   # a wave lasts 2 s around its event frame
REST_NOISE_M = 0.002


def marker_sequence(positions, subsets=None) -> MarkerSequence:
    """`positions` (frames, 6, 3) as markers m0..m5: torso m0-m1, left arm m2-m3, right arm m4-m5."""
    names = tuple(f"m{k}" for k in range(positions.shape[1]))
    subsets = subsets or {"torso": names[0:2], "arm_l": names[2:4], "arm_r": names[4:6]}
    return MarkerSequence(positions, RATE_HZ, names, source="synthetic",
                          subsets=subsets, end_effectors=(names[1], names[3], names[5]))


def wave_recording(rng, n_frames, events, f_hz=2.0) -> MarkerSequence:
    """Six markers at rest with noise; the left hand waves at `f_hz` around each event frame."""
    p = np.zeros((n_frames, 6, 3))
    p[:, :, 1] = np.array([0.0, 0.5, 0.4, 0.2, 0.4, 0.2])
    p[:, :, 0] = np.array([0.0, 0.0, 0.2, 0.25, -0.2, -0.25])
    p += REST_NOISE_M * rng.normal(size=p.shape)
    t = np.arange(n_frames) / RATE_HZ
    for e in events:
        span = slice(e - WAVE_HALF_FRAMES, e + WAVE_HALF_FRAMES)
        p[span, 3, 1] += 0.3 + 0.1 * np.sin(2 * np.pi * f_hz * t[span])
    return marker_sequence(p)
