"""Appendix A: closed-form weighted top-view rigid registration of a capture onto the robot.

Eq. A.1 minimises sum_i w_i |p_i - T p'_i|^2 over a rotation theta about the vertical and a
horizontal translation; A.2-A.4 give the optimum. The thesis' frame has z up; ours has y up,
so its top-view (x, y) is our (x, z). A vertical offset (weighted mean height difference) is
added to the thesis' three unknowns: the robot sits, the people we record mostly stand, and
the appearance feature a(t) must not encode that. The weighted RMS residual of A.1 is the
dissimilarity that rejects a capture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TopViewTransform:
    theta_rad: float
    offset_m: np.ndarray      # (3,) translation: x_o, vertical, z_o
    dissimilarity_m: float    # weighted RMS residual after registration (eq. A.1)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Rotate about the vertical, then translate; any leading shape (..., 3)."""
        c, s = np.cos(self.theta_rad), np.sin(self.theta_rad)
        out = np.empty_like(points)
        out[..., 0] = c * points[..., 0] + s * points[..., 2]
        out[..., 1] = points[..., 1]
        out[..., 2] = -s * points[..., 0] + c * points[..., 2]
        return out + self.offset_m


def register_top_view(robot_pts: np.ndarray, human_pts: np.ndarray, weights: np.ndarray) -> TopViewTransform:
    """Eq. A.2-A.4 for robot markers p_i and human markers p'_i (both (N, 3))."""
    w = np.asarray(weights, dtype=np.float64)
    sw = w.sum()
    x, z = robot_pts[:, 0], robot_pts[:, 2]
    xh, zh = human_pts[:, 0], human_pts[:, 2]
    xb, zb, xhb, zhb = (w * x).sum(), (w * z).sum(), (w * xh).sum(), (w * zh).sum()
    num = (w * (x * zh - xh * z)).sum() - (xb * zhb - xhb * zb) / sw      # eq. A.2
    den = (w * (x * xh + z * zh)).sum() - (xb * xhb + zb * zhb) / sw
    theta = float(np.arctan2(num, den))
    c, s = np.cos(theta), np.sin(theta)
    x_o = (xb - xhb * c - zhb * s) / sw                                   # eq. A.3
    z_o = (zb + xhb * s - zhb * c) / sw                                   # eq. A.4
    y_o = (w * (robot_pts[:, 1] - human_pts[:, 1])).sum() / sw
    t = TopViewTransform(theta, np.array([x_o, y_o, z_o]), 0.0)
    resid = robot_pts - t.apply(human_pts)
    dis = float(np.sqrt((w * (resid ** 2).sum(axis=1)).sum() / sw))
    return TopViewTransform(theta, t.offset_m, dis)
