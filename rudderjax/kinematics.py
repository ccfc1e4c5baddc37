"""Kinematics of the operating point: drift, yaw and loading angles, and the (u, n) quadrant.

Conventions (docs/model.md, "Conventions"): ship-fixed axes x forward, y to starboard, z down; u, v the
velocity of the ship along x, y (v > 0 to starboard); r > 0 turns the bow to starboard; n > 0 turns
the propeller ahead. All angles are radians here and range over [-pi, pi] ("the range of the arctan
function in this research is extended to [-pi, pi] for four quadrants", sec. 2).

The operating points of a grid (force maps, sensitivity maps) are :func:`rudderjax.forcemap.grid.grid_points`.
"""

from __future__ import annotations

import jax.numpy as jnp

from ._numerics import safe_atan2

__all__ = [
    "drift_angle",
    "yaw_angle",
    "loading_angle",
    "apparent_loading_angle",
    "quadrant",
    "quadrant_masks",
]


def drift_angle(u, v):
    """Drift angle beta = arctan(-v/u), eq. (2.1), four-quadrant [rad]. u, v in m/s."""
    return safe_atan2(-v, u)


def yaw_angle(u, r, *, L_pp):
    """Yaw angle gamma = arctan(0.5 r L / u), eq. (2.2), four-quadrant [rad].

    Args:
        u: surge velocity [m/s]; r: yaw rate [rad/s]; L_pp: length between perpendiculars [m].
    """
    return safe_atan2(0.5 * r * L_pp, u)


def loading_angle(u, n, *, D_P, w_T):
    """Propeller loading angle eps = arctan((1 - w_T) u / (0.7 pi n D_P)), eq. (4.2) [rad]."""
    return safe_atan2((1.0 - w_T) * u, 0.7 * jnp.pi * n * D_P)


def apparent_loading_angle(u, n, *, D_P):
    """Apparent propeller loading angle eps* = arctan(u / (0.7 pi n D_P)), eq. (4.3) [rad]."""
    return safe_atan2(u, 0.7 * jnp.pi * n * D_P)


def quadrant_masks(u, n):
    """Boolean masks (q1, q2, q3, q4) of the (u, n) quadrants exactly as the paper bounds them (sec. 1).

    Q1: u >= 0, n >= 0;  Q2: u >= 0, n < 0;  Q3: u < 0, n <= 0;  Q4: u < 0, n > 0.
    """
    ahead = u >= 0
    return ahead & (n >= 0), ahead & (n < 0), (~ahead) & (n <= 0), (~ahead) & (n > 0)


def quadrant(u, n):
    """The quadrant number 1..4 of each (u, n) (integer array)."""
    q1, q2, q3, _ = quadrant_masks(u, n)
    return jnp.where(q1, 1, jnp.where(q2, 2, jnp.where(q3, 3, 4)))
