"""The rudder component: this package's four-quadrant rudder (:class:`FourQuadrantRudder`), or the MMG
standard rudder as a reference (:class:`MMGRudder`, with its own values), turned into hull forces with the
interaction values both share (:class:`RudderInteraction`: t_R, a_H, x_H, x_R; Yasukawa & Yoshimura 2015,
eq. (17)-(26)).

Sign convention. This package counts delta > 0 with the trailing edge to port (model.md); the MMG
standard counts delta > 0 to starboard. Everything here takes the package's delta; the one conversion
is :func:`mmg_angle` (delta_MMG = -delta), used by the MMG rudder only (tested).

Four-quadrant rudder (the package's F_X, F_Y from :func:`rudderjax.evaluate`, along x and y):

    Y_R = (1 + a_H) F_Y,   N_R = (x_R + a_H x_H) F_Y
    X_R = (1 - t_R) (F_X(delta) - F_X(0))        "difference" form (default)
    X_R = (1 - t_R) F_X(delta)                   "direct" form

R'_0 is measured with the rudder at 0 deg, so the rudder's drag at delta = 0 is in it already. The
difference form takes F_X(0) at the same ship motion out again: X_R(delta = 0) = 0 at any drift and
yaw, exactly as in the MMG rudder, whose X_R = -(1 - t_R) F_N sin delta. The direct form counts that
drag twice unless R'_0 is reduced by it.

MMG standard rudder (eq. (17)-(26)), in MMG signs:

    F_N = 1/2 rho A_R U_R^2 f_alpha sin alpha_R,   alpha_R = delta_MMG - atan2(v_R, u_R)
    u_R = eps u_P sqrt(eta (1 + kappa (sqrt(1 + 8 K_T/(pi J^2)) - 1))^2 + (1 - eta)),   u_P = (1 - w_P) u
    v_R = U gamma_R beta_R,   beta_R = beta - l'_R r',   gamma_R = gamma_R+ (beta_R > 0), gamma_R- (beta_R <= 0)
    X_R = -(1 - t_R) F_N sin delta_MMG,   Y_R = -(1 + a_H) F_N cos delta_MMG,   N_R = -(x_R + a_H x_H) F_N cos delta_MMG

with u_P sqrt(1 + 8K_T/(pi J^2)) written as sqrt(u_P^2 + 8 K_T n^2 D_P^2 / pi) (no division by J).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from .._numerics import safe_atan2, safe_sqrt
from ..model import evaluate

__all__ = ["RudderInteraction", "FourQuadrantRudder", "MMGRudder", "X_FORMS", "mmg_angle"]

X_FORMS = ("difference", "direct")


def mmg_angle(delta):
    """delta_MMG [rad] (> 0 to starboard) from this package's delta [rad] (> 0 trailing edge to port)."""
    return -delta


class RudderInteraction(eqx.Module):
    """The hull-rudder interaction values of the MMG method that both rudders use (dimensionless).

    Attributes:
        t_R: steering resistance deduction factor; a_H: rudder force increase factor;
        x_H: position of the additional lateral force x'_H; x_R: rudder position x'_R (-0.5).
    """

    t_R: jax.Array
    a_H: jax.Array
    x_H: jax.Array
    x_R: jax.Array

    def hull_forces(self, F_X_net, F_Y, *, L_pp):
        """(X_R, Y_R, N_R) [N, N, N m] from a rudder's net longitudinal and lateral force [N], eq. (17)-(19)."""
        lever = (self.x_R + self.a_H * self.x_H) * L_pp
        return (1.0 - self.t_R) * F_X_net, (1.0 + self.a_H) * F_Y, lever * F_Y

    def lever(self, L_pp):
        """(x_R + a_H x_H) L_pp [m]: the lever of the rudder's lateral force about midship."""
        return (self.x_R + self.a_H * self.x_H) * L_pp


class FourQuadrantRudder(eqx.Module):
    """This package's rudder (:func:`rudderjax.evaluate`) as the ship's rudder (module docstring).

    Attributes:
        x_form: "difference" (default: X_R from F_X(delta) - F_X(0)) or "direct" (from F_X(delta)) (static).
    """

    x_form: str = eqx.field(static=True, default="difference")
    name: ClassVar[str] = "four-quadrant"

    def __check_init__(self):
        if self.x_form not in X_FORMS:
            raise ValueError(f"x_form must be one of {X_FORMS}, got {self.x_form!r}")

    def forces(self, mship, coefficients, u, v, r, n, delta, w_P, *, thrust, torque_model):
        """(X_R, Y_R, N_R, F_Q [N m], F_X [N], F_Y [N]): the hull forces, and the rudder's own F_X, F_Y,
        F_Q at delta (``coefficients``: the set with the ship's wake change; ``w_P``, ``thrust``: unused)."""
        ship = mship.ship
        # delta and delta = 0 in one call (the kinematics are shared by broadcasting)
        deltas = jnp.stack([delta, jnp.zeros_like(delta)], axis=-1)
        f = evaluate(
            ship, coefficients, u[..., None], v[..., None], r[..., None], n[..., None], deltas, torque_model=torque_model
        )
        F_X, F_Y, F_Q = f.F_X[..., 0], f.F_Y[..., 0], f.F_Q[..., 0]
        F_X_net = F_X - f.F_X[..., 1] if self.x_form == "difference" else F_X
        X_R, Y_R, N_R = mship.interaction.hull_forces(F_X_net, F_Y, L_pp=ship.L_pp)
        return X_R, Y_R, N_R, F_Q, F_X, F_Y


class MMGRudder(eqx.Module):
    """The MMG standard rudder (module docstring), with its own values (dimensionless; lengths by L_pp).

    Its eta is the ship's D_P / H_R (H_R the rudder height of :class:`rudderjax.Ship`).

    Attributes:
        f_alpha: lift gradient of the normal force [1/rad]; A_R: rudder area of the MMG rudder [m^2].
        epsilon: (1 - w_R)/(1 - w_P); kappa: the slipstream factor of u_R.
        gamma_R_pos, gamma_R_neg: flow straightening for beta_R > 0 and <= 0; l_R: l'_R.
    """

    f_alpha: jax.Array
    A_R: jax.Array
    epsilon: jax.Array
    kappa: jax.Array
    gamma_R_pos: jax.Array
    gamma_R_neg: jax.Array
    l_R: jax.Array
    name: ClassVar[str] = "mmg"

    def normal_force(self, mship, u, v, r, delta, w_P, jet_loading):
        """(F_N [N], alpha_R [rad, MMG sign], U_R [m/s]) at u, v_m [m/s], r [rad/s], the package's delta
        [rad]; ``w_P``: wake fraction at the propeller [-]; ``jet_loading``: u_P^2 8 K_T/(pi J^2) [m^2/s^2]."""
        ship, L_pp = mship.ship, mship.ship.L_pp
        d = mmg_angle(delta)
        U = safe_sqrt(u * u + v * v)
        beta = safe_atan2(-v, u)
        r_prime = jnp.where(U > 0, r * L_pp / jnp.where(U > 0, U, 1.0), 0.0)
        beta_R = beta - self.l_R * r_prime
        gamma_R = jnp.where(beta_R > 0, self.gamma_R_pos, self.gamma_R_neg)
        v_R = U * gamma_R * beta_R
        u_P = (1.0 - w_P) * u
        eta = ship.propeller.D_P / ship.rudder.height
        jet = u_P + self.kappa * (safe_sqrt(u_P * u_P + jet_loading) - u_P)
        u_R = self.epsilon * safe_sqrt(eta * jet * jet + (1.0 - eta) * u_P * u_P)
        alpha_R = d - safe_atan2(v_R, u_R)
        U_R2 = u_R * u_R + v_R * v_R
        F_N = 0.5 * ship.rho * self.A_R * U_R2 * self.f_alpha * jnp.sin(alpha_R)
        return F_N, alpha_R, safe_sqrt(U_R2)

    def forces(self, mship, coefficients, u, v, r, n, delta, w_P, *, thrust, torque_model):
        """(X_R, Y_R, N_R, F_Q = 0, F_X, F_Y): the hull forces (eq. (17)-(19)) and the normal force's
        components; the jet loading from ``thrust`` (``coefficients``: the set with the ship's wake change)."""
        jet = thrust.jet_loading(mship, coefficients, u, n, w_P)
        F_N, _, _ = self.normal_force(mship, u, v, r, delta, w_P, jet)
        d = mmg_angle(delta)
        it = mship.interaction
        X_R = -(1.0 - it.t_R) * F_N * jnp.sin(d)
        Y_R = -(1.0 + it.a_H) * F_N * jnp.cos(d)
        N_R = -it.lever(mship.ship.L_pp) * F_N * jnp.cos(d)
        return X_R, Y_R, N_R, jnp.zeros_like(F_N), -F_N * jnp.sin(-delta), -F_N * jnp.cos(-delta)
