"""Parametric motion synthesis (thesis 3.4.3): a gesture for any parameter as the
Welsch-weighted blend of its time-aligned examples (eq. 3.10).

    w_i = exp(-D(p~, p_i)^2 / c) / sum_j exp(-D(p~, p_j)^2 / c)

D is the Euclidean distance between parameter vectors measured in grid steps: each parameter
is divided by the examples' typical spacing along it (metres and radians would not mix
otherwise, and a parameter sampled twice as densely must not weigh twice as little); c is then
in steps squared, `DEFAULT_C_STEPS2` unless given, so neighbours one step away still blend in.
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


DEFAULT_C_STEPS2 = 0.35


def spacing(params: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Typical spacing of the examples along each parameter: the median gap between their
    distinct values, where values closer than 5 % of the spread count as one (measured
    parameters of one grid row differ a little); `fallback` where a parameter barely varies."""
    out = np.empty(params.shape[1])
    for k in range(params.shape[1]):
        v = np.sort(params[:, k])
        gaps = np.diff(v)
        gaps = gaps[gaps > 0.05 * max(v[-1] - v[0], 1e-12)]
        out[k] = np.median(gaps) if gaps.size else fallback[k]
    return np.maximum(out, 1e-12)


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
        if not hasattr(self, "_step"):
            self._step = spacing(self.params, np.maximum(self.param_upper - self.param_lower, 1e-12))
        return p / self._step

    def weights(self, target: np.ndarray) -> np.ndarray:
        sp = self._scaled(self.params)
        c = self.c if self.c is not None else DEFAULT_C_STEPS2
        return welsch_weights(self._scaled(np.asarray(target, dtype=float)), sp, c)

    def synthesize(self, target: np.ndarray) -> np.ndarray:
        """(T, D) blend for the target parameter."""
        w = self.weights(target)
        return np.tensordot(w, self.trajectories, axes=1)
