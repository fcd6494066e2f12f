"""The spatio-temporal motion feature f(t) of eq. 3.1-3.7 (129-D).

m(t): for each body-part subset (torso, left arm, right arm), the Morlet spectrum of the
marker velocities over 40 scales, eq. 3.3 (3 x 40). a(t): the end effectors' positions in the
registered frame, eq. 3.6 (head, left hand, right hand: 3 x 3).

Two choices where the thesis is silent: eq. 3.3 sums over the subset's markers, which would
make m grow with the marker count; we take the root mean instead, so a 4-marker Kinect arm
and a 7-marker MVN torso land in one space (the independence 3.3.2 claims). And m is
log-compressed, log(1 + s / s_ref), so k-means does not spend every centre on the few
fastest frames (the spectrum spans three decades between rest and a quick wave).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mocap.marker_sequence import MarkerSequence
from ..mocap.skeleton_map import SUBSETS
from .wavelet import log_frequencies, morlet_cwt_power, scales_for_frequencies

M_FACTORS = tuple(f"m_{s}" for s in SUBSETS)
A_FACTORS = tuple(f"a_{s}" for s in SUBSETS)
FACTORS = M_FACTORS + A_FACTORS


@dataclass(frozen=True)
class FeatureConfig:
    n_scales: int = 40            # the thesis' frequency resolution
    f_min_hz: float = 0.25        # slowest scale: a 4 s sway
    f_max_hz: float = 7.5         # fastest: half the 30 Hz Nyquist, above Kinect jitter
    spectrum_ref: float = 0.02    # s_ref of the log compression (m/s * sqrt(s))

    @property
    def frequencies_hz(self) -> np.ndarray:
        return log_frequencies(self.f_min_hz, self.f_max_hz, self.n_scales)

    @property
    def dim(self) -> int:
        return 3 * self.n_scales + 9

    def factor_slices(self) -> dict[str, slice]:
        n = self.n_scales
        out = {f: slice(k * n, (k + 1) * n) for k, f in enumerate(M_FACTORS)}
        out.update({f: slice(3 * n + 3 * k, 3 * n + 3 * (k + 1)) for k, f in enumerate(A_FACTORS)})
        return out


def valid_frames(seq: MarkerSequence) -> np.ndarray:
    """Frames whose velocity is defined: the frame and both neighbours are tracked."""
    ok = seq.tracked()
    out = ok.copy()
    out[1:] &= ok[:-1]
    out[:-1] &= ok[1:]
    return out


def movement_spectra(seq: MarkerSequence, cfg: FeatureConfig = FeatureConfig()) -> np.ndarray:
    """s_subset(w, t) of eq. 3.3 for the three subsets -> (T, 3, n_scales), uncompressed."""
    p = seq.positions_m
    vel = np.gradient(p, axis=0) * seq.rate_hz if len(p) > 2 else np.diff(p, axis=0, append=p[-1:]) * seq.rate_hz
    vel = np.where(np.isfinite(vel), vel, 0.0)
    scales = scales_for_frequencies(cfg.frequencies_hz)
    out = np.empty((len(p), 3, cfg.n_scales))
    for k, s in enumerate(SUBSETS):
        idx = seq.indices(seq.subsets[s])
        sig = vel[:, idx].reshape(len(p), -1)
        out[:, k] = np.sqrt(morlet_cwt_power(sig, seq.rate_hz, scales) / len(idx))
    return out


def motion_features(seq: MarkerSequence, cfg: FeatureConfig = FeatureConfig()) -> tuple[np.ndarray, np.ndarray]:
    """f(t) of eq. 3.7 -> ((T, 129) features, (T,) valid mask). Invalid rows are NaN."""
    spectra = movement_spectra(seq, cfg)
    m = np.log1p(spectra / cfg.spectrum_ref).reshape(len(spectra), -1)
    a = seq.positions_m[:, seq.indices(seq.end_effectors)].reshape(len(spectra), -1)
    f = np.concatenate([m, a], axis=1)
    valid = valid_frames(seq)
    f[~valid] = np.nan
    return f, valid


def pose_features(seq: MarkerSequence) -> tuple[np.ndarray, np.ndarray]:
    """The coordinate data p (every subset marker, registered frame) for methods (b) and (d)."""
    names = [n for s in SUBSETS for n in seq.subsets[s]]
    p = seq.positions_m[:, seq.indices(names)].reshape(seq.n_frames, -1).copy()
    valid = seq.tracked()
    p[~valid] = np.nan
    return p, valid
