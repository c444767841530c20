"""Dead reckoning: integrate per-interval odometry increments into a planar trajectory.

Frame: start at (0, 0, 0), x forward, y left, theta counter-clockwise (rad). Per interval i:
D = (D_L + D_R) / 2, x += D cos(theta + d_theta/2), y += D sin(theta + d_theta/2),
theta += d_theta (the midpoint-heading form of the paper's differential odometry, Eq. 3).
Vectorised: cumulative sum of d_theta, midpoint headings, then cumulative sums of the increments.
"""

from __future__ import annotations

import numpy as np

from odometry.rules import OdometryIncrements

__all__ = ["dead_reckon", "final_pose"]


# Intervals per block: the temporaries stay in cache; headings and positions carry over.
BLOCK = 1 << 15


def dead_reckon(increments: OdometryIncrements) -> np.ndarray:
    """Integrate M intervals into poses, shape (M + 1, 3): columns x (m), y (m), theta (rad).

    Row 0 is the start (0, 0, 0); row i the pose after interval i. theta is accumulated,
    not wrapped to (-pi, pi].
    """
    d_left, d_right, d_theta = increments
    m = d_theta.shape[0]
    pose = np.empty((m + 1, 3))
    pose[0] = 0.0
    for start in range(0, m, BLOCK):
        stop = min(start + BLOCK, m)
        before, after = pose[start:stop], pose[start + 1 : stop + 1]
        d_th = d_theta[start:stop]
        np.cumsum(d_th, out=after[:, 2])
        after[:, 2] += before[0, 2]
        mid = np.multiply(d_th, 0.5)  # theta_{i-1} + d_theta_i / 2
        mid += before[:, 2]
        distance = np.add(d_left[start:stop], d_right[start:stop])
        distance *= 0.5  # D = (D_L + D_R) / 2
        step = np.cos(mid)
        step *= distance
        np.cumsum(step, out=after[:, 0])
        after[:, 0] += before[0, 0]
        np.sin(mid, out=step)
        step *= distance
        np.cumsum(step, out=after[:, 1])
        after[:, 1] += before[0, 1]
    return pose


def final_pose(increments: OdometryIncrements) -> tuple[float, float, float]:
    """The end pose (x m, y m, theta rad, accumulated) of :func:`dead_reckon`."""
    x, y, theta = dead_reckon(increments)[-1]
    return float(x), float(y), float(theta)
