"""Kinematics of the operating point: drift, yaw and loading angles, and the (u, n) quadrant.

Conventions (docs/model.md, "Conventions"): ship-fixed axes x forward, y to starboard, z down; u, v the
velocity of the ship along x, y (v > 0 to starboard); r > 0 turns the bow to starboard; n > 0 turns
the propeller ahead. All angles are radians here and range over [-pi, pi] ("the range of the arctan
function in this research is extended to [-pi, pi] for four quadrants", sec. 2).

Operating points of a grid (force maps, sensitivity maps) share one reference speed V_ref and are fixed
by three angles: U_s = V_ref sin(eps*), 0.7 pi n D_P = V_ref cos(eps*), u = U_s cos(beta),
v = -U_s sin(beta), r = 2 u tan(gamma) / L_pp (:func:`grid_points`), so that
V_ref^2 = u^2 + v^2 + (0.7 pi n D_P)^2 over the grid; at beta = gamma = 0 this is the paper's eps* (4.3).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp
import numpy as np

from ._misc import safe_atan2

if TYPE_CHECKING:
    from .ship import Ship

__all__ = [
    "drift_angle",
    "yaw_angle",
    "loading_angle",
    "apparent_loading_angle",
    "quadrant",
    "quadrant_masks",
    "reference_speed",
    "grid_points",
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


def reference_speed(ship: Ship) -> float:
    """V_ref = sqrt(u_ref^2 + (0.7 pi n_ref D_P)^2) [m/s] of the ship's reference point (u_ref, n_ref)."""
    return float(np.hypot(ship.u_ref, 0.7 * np.pi * ship.n_ref * ship.propeller.D_P))


def grid_points(ship: Ship, eps_star, beta, gamma, V_ref):
    """(u [m/s], v [m/s], r [rad/s], n [1/s]) of grid angles (broadcasting), as the module docstring defines them.

    Args:
        ship: the ship (its L_pp [m] and propeller diameter D_P [m]).
        eps_star: loading angle of the grid [rad]: U_s = V_ref sin, 0.7 pi n D_P = V_ref cos (eq. (4.3) at beta = 0).
        beta: drift angle of the grid [rad]: u = U_s cos, v = -U_s sin (eq. (2.1) for U_s > 0).
        gamma: yaw angle of the grid [rad]: r = 2 u tan / L_pp (eq. (2.2) for u > 0).
        V_ref: reference speed [m/s], e.g. :func:`reference_speed`.
    """
    U_s = V_ref * jnp.sin(eps_star)
    u = U_s * jnp.cos(beta)
    v = -U_s * jnp.sin(beta)
    r = 2.0 * u * jnp.tan(gamma) / ship.L_pp
    n = V_ref * jnp.cos(eps_star) / (0.7 * jnp.pi * ship.propeller.D_P)
    return u, v, r, n
