"""The 3-DOF (surge, sway, yaw) equations of motion of the MMG standard method about midship
(Yasukawa & Yoshimura 2015, eq. (4)-(6)), and the assembly of the hull, propeller and rudder forces.

    (m + m_x) du/dt - (m + m_y) v_m r - x_G m r^2 = X_H + X_R + X_P
    (m + m_y) dv_m/dt + (m + m_x) u r + x_G m dr/dt = Y_H + Y_R                                   (4)
    (I_zG + x_G^2 m + J_z) dr/dt + x_G m (dv_m/dt + u r) = N_H + N_R

    dx_0/dt = u cos psi - v_m sin psi,   dy_0/dt = u sin psi + v_m cos psi,   dpsi/dt = r          (x_0 north, y_0 east)

Components: :mod:`~rudderjax.manoeuvring.hull`, :mod:`~rudderjax.manoeuvring.propeller` (the thrust
model: :class:`~rudderjax.manoeuvring.FourQuadrantThrust` or :class:`~rudderjax.manoeuvring.MMGThrust`),
:mod:`~rudderjax.manoeuvring.rudder` (the rudder: :class:`~rudderjax.manoeuvring.FourQuadrantRudder` or
:class:`~rudderjax.manoeuvring.MMGRudder`). The wake fraction w_P(beta_P) of eq. (16) is computed once and
shared: the MMG thrust and rudder use it directly; the four-quadrant thrust and rudder see it as the
package's wake table scaled by w_P/w_P0 (:func:`wake_coefficients`).
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp

from .propeller import FourQuadrantThrust, MMGThrust
from .rudder import FourQuadrantRudder, MMGRudder
from .ships import ManoeuvringShip

__all__ = ["Forces", "ship_forces", "accelerations", "wake_coefficients", "drift_and_yaw"]


class Forces(NamedTuple):
    """Forces on the ship at one instant [N, N m], and what produced them.

    Attributes:
        X_H, Y_H, N_H: hull; X_P: propeller; X_R, Y_R, N_R: rudder (as hull forces); X, Y, N: totals.
        T: thrust [N]; w_P: wake fraction at the propeller [-]; F_Q: the four-quadrant rudder's stock
            torque [N m] (0 with the MMG rudder, which has no torque model); F_X, F_Y: the rudder's own
            forces (four-quadrant) or the MMG normal force's components [N].
    """

    X_H: object
    Y_H: object
    N_H: object
    X_P: object
    X_R: object
    Y_R: object
    N_R: object
    X: object
    Y: object
    N: object
    T: object
    w_P: object
    F_Q: object
    F_X: object
    F_Y: object


def drift_and_yaw(u, v, r, L_pp):
    """beta = atan2(-v_m, u) [rad] and r' = r L_pp / U [-], 0 at U = 0 (guarded)."""
    U2 = u * u + v * v
    moving = U2 > 0
    U = jnp.sqrt(jnp.where(moving, U2, 1.0))
    beta = jnp.where(moving, jnp.arctan2(jnp.where(moving, -v, 0.0), jnp.where(moving, u, 1.0)), 0.0)
    return beta, jnp.where(moving, r * L_pp / U, 0.0)


def wake_coefficients(mship: ManoeuvringShip, w_P):
    """The four-quadrant coefficient set with its wake table w_T(eps*) scaled by w_P / w_P0 (eq. (16))."""
    c = mship.coefficients
    ratio = mship.propeller.wake_ratio(w_P)
    return eqx.tree_at(lambda s: s.w_T.values, c, c.w_T.values * ratio)


def ship_forces(
    mship: ManoeuvringShip,
    u,
    v,
    r,
    n,
    delta,
    *,
    rudder: FourQuadrantRudder | MMGRudder | None = None,
    propeller: FourQuadrantThrust | MMGThrust | None = None,
    torque_model: str = "5.3",
) -> Forces:
    """Hull, propeller and rudder forces at u, v_m [m/s], r [rad/s], n [1/s] and the rudder angle delta [rad]
    (this package's sign: > 0 trailing edge to port).

    Args:
        rudder: the rudder (default :class:`FourQuadrantRudder`; the ship's MMG rudder is ``mship.mmg_rudder``).
        propeller: the thrust model (default :class:`FourQuadrantThrust`; the ship's MMG polynomial is
            ``mship.mmg_thrust``).
        torque_model: the four-quadrant stock torque's, "2.9", "5.3", "5.12" or "combined" (static).
    """
    rudder = FourQuadrantRudder() if rudder is None else rudder
    propeller = FourQuadrantThrust() if propeller is None else propeller
    if not isinstance(rudder, (FourQuadrantRudder, MMGRudder)):
        raise TypeError(f"rudder must be FourQuadrantRudder() or an MMGRudder, got {rudder!r}")
    if not isinstance(propeller, (FourQuadrantThrust, MMGThrust)):
        raise TypeError(f"propeller must be FourQuadrantThrust() or an MMGThrust, got {propeller!r}")
    u, v, r, n, delta = (jnp.asarray(x, dtype=jnp.result_type(float)) for x in (u, v, r, n, delta))
    s, L, d = mship.ship, mship.ship.L_pp, mship.ship.T
    beta, r_prime = drift_and_yaw(u, v, r, L)
    w_P = mship.propeller.wake(beta, r_prime)
    c = wake_coefficients(mship, w_P)
    X_H, Y_H, N_H = mship.hull.forces(u, v, r, L_pp=L, d=d, rho=s.rho, m_x=mship.mass.m_x, m_y=mship.mass.m_y)
    T = propeller.thrust(mship, c, u, n, w_P)
    X_P = mship.propeller.surge_force(T)
    X_R, Y_R, N_R, F_Q, F_X, F_Y = rudder.forces(mship, c, u, v, r, n, delta, w_P, thrust=propeller, torque_model=torque_model)
    X, Y, N = X_H + X_P + X_R, Y_H + Y_R, N_H + N_R
    return Forces(X_H, Y_H, N_H, X_P, X_R, Y_R, N_R, X, Y, N, T, w_P, F_Q, F_X, F_Y)


def accelerations(mship: ManoeuvringShip, X, Y, N, u, v, r):
    """(du/dt, dv_m/dt, dr/dt) from eq. (4), the sway-yaw pair solved as a 2x2 system."""
    M = mship.mass
    m, x_G = M.m, M.x_G
    du = (X + (m + M.m_y) * v * r + x_G * m * r * r) / (m + M.m_x)
    a11, a12 = m + M.m_y, x_G * m
    a21, a22 = x_G * m, M.I_zG + x_G * x_G * m + M.J_z
    b1 = Y - (m + M.m_x) * u * r
    b2 = N - x_G * m * u * r
    det = a11 * a22 - a12 * a21
    return du, (a22 * b1 - a12 * b2) / det, (a11 * b2 - a21 * b1) / det
