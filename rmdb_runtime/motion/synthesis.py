"""Parametric motion synthesis (thesis 3.4.3): a gesture for any parameter as the
Welsch-weighted blend of its time-aligned examples (eq. 3.10).

    w_i = exp(-D(p~, p_i)^2 / c) / sum_j exp(-D(p~, p_j)^2 / c)

D is the Euclidean distance between parameter vectors after scaling each parameter by its
range (metres and radians would not mix otherwise); c is set from the examples' spacing so
that an example half a grid step away weighs about a third of the nearest one, unless given.
Examples are aligned beforehand (dynamic time warping, `dtw.py`) so the blend does not
average a stroke with a pause.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def welsch_weights(target: np.ndarray, params: np.ndarray, c: float) -> np.ndarray:
    """Eq. 3.10 for one target (P,) against example parameters (E, P); sums to one."""
    d2 = ((params - target[None, :]) ** 2).sum(axis=1)
    z = -(d2 - d2.min()) / c                 # shifted: the same weights, no underflow
    w = np.exp(z)
    return w / w.sum()


def default_c(params: np.ndarray) -> float:
    """c from the median nearest-neighbour distance between examples (scaled parameters)."""
    if len(params) < 2:
        return 1.0
    d = np.sqrt(((params[:, None, :] - params[None, :, :]) ** 2).sum(axis=2))
    np.fill_diagonal(d, np.inf)
    nn = float(np.median(d.min(axis=1)))
    return max(nn * nn, 1e-12)


@dataclass
class ExampleSet:
    """Aligned examples of one gesture: trajectories (E, T, D) over `channels`, their key
    frame, and the parameter of each example (E, P) as measured at that key frame."""

    name: str
    channels: np.ndarray
    trajectories: np.ndarray
    key_frame: int
    params: np.ndarray
    param_names: tuple[str, ...]
    param_lower: np.ndarray
    param_upper: np.ndarray
    c: float | None = None

    def _scaled(self, p: np.ndarray) -> np.ndarray:
        return (p - self.param_lower) / np.maximum(self.param_upper - self.param_lower, 1e-12)

    def weights(self, target: np.ndarray) -> np.ndarray:
        sp = self._scaled(self.params)
        c = self.c if self.c is not None else default_c(sp)
        return welsch_weights(self._scaled(np.asarray(target, dtype=float)), sp, c)

    def synthesize(self, target: np.ndarray) -> np.ndarray:
        """(T, D) blend for the target parameter."""
        w = self.weights(target)
        return np.tensordot(w, self.trajectories, axes=1)
