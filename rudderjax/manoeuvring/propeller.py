"""The propeller component of the MMG standard method (Yasukawa & Yoshimura 2015, eq. (10)-(16)): its
interaction with the hull (:class:`PropellerInteraction`: t_P, the wake w_P(beta_P)) and a choice of thrust
model, :class:`FourQuadrantThrust` (this package's (4.1), the default) or :class:`MMGThrust` (the MMG
open-water polynomial, with its own k_0, k_1, k_2). The ship's propeller itself (D_P, C_T(eps)) is
:class:`rudderjax.ship.Propeller`.

    X_P   = T - t_P max(T, 0)                                                  (10), t_P on ahead thrust only
    beta_P = beta - x'_P r'                                                    (15)
    (1 - w_P)/(1 - w_P0) = 1 + [1 - exp(-C_1 |beta_P|)] (C_2 - 1),  C_2 = C_2+ (beta_P > 0), C_2- (beta_P <= 0)   (16)
    MMG:           T = rho n^2 D_P^4 K_T(J_P),  K_T = k_0 + k_1 J + k_2 J^2,  J_P = u (1 - w_P) / (n D_P)   (11)-(13)
    four-quadrant: T = (4.1) with the ship's C_T(eps) curve and w_T = w_T(eps*) w_P(beta_P) / w_P0

The MMG thrust is written as rho (k_0 n^2 D^4 + k_1 n u_P D^3 + k_2 u_P^2 D^2), finite at n = 0, but its
polynomial is a first-quadrant fit: use the four-quadrant thrust whenever n or u changes sign (crash
stop). The four-quadrant thrust keeps the package's own wake table w_T(eps*) (the MMG w_P0 ahead, 0
astern) and scales it by the MMG wake change, so that the thrust and the rudder inflow (which reads the
same table) see the drift and yaw of the MMG wake. The thrust deduction acts on positive thrust only
(the suction of a propeller pulling ahead; the MMG t_P is an ahead value): a decision, documented in
docs/guides/manoeuvring.md.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from ..kinematics import apparent_loading_angle, loading_angle
from ..propeller import thrust as four_quadrant_thrust

__all__ = ["PropellerInteraction", "FourQuadrantThrust", "MMGThrust"]


class PropellerInteraction(eqx.Module):
    """The MMG propeller-hull values (dimensionless).

    Attributes:
        t_P: thrust deduction factor; w_P0: wake fraction at the propeller in straight running.
        x_P: longitudinal position of the propeller x'_P = x_P / L_pp (negative aft).
        C_1, C_2_pos, C_2_neg: wake change with the inflow angle beta_P, eq. (16) (C_2 = 1: no change).
    """

    t_P: jax.Array
    w_P0: jax.Array
    x_P: jax.Array
    C_1: jax.Array
    C_2_pos: jax.Array
    C_2_neg: jax.Array

    def wake(self, beta, r_prime):
        """w_P [-] at the drift angle beta [rad] and r' [-]: eq. (15)-(16)."""
        beta_P = beta - self.x_P * r_prime
        C_2 = jnp.where(beta_P > 0, self.C_2_pos, self.C_2_neg)
        ratio = 1.0 + (1.0 - jnp.exp(-self.C_1 * jnp.abs(beta_P))) * (C_2 - 1.0)
        return 1.0 - (1.0 - self.w_P0) * ratio

    def wake_ratio(self, w_P):
        """w_P / w_P0: the factor on the package's wake table w_T(eps*) (1 when w_P0 = 0)."""
        return jnp.where(self.w_P0 > 0, w_P / jnp.where(self.w_P0 > 0, self.w_P0, 1.0), 1.0)

    def surge_force(self, T):
        """X_P = T - t_P max(T, 0) [N], eq. (10) with the deduction on ahead thrust only."""
        return T - self.t_P * jnp.maximum(T, 0.0)


def _four_quadrant_wake(mship, coefficients, u, n, ratio):
    """w_T(eps*) w_P/w_P0 [-]: the package's wake table at the operating point, scaled by the MMG wake change."""
    eps_star = apparent_loading_angle(u, n, D_P=mship.ship.propeller.D_P)
    return coefficients.w_T(eps_star, principal=True) * ratio


class FourQuadrantThrust(eqx.Module):
    """This package's thrust (4.1) with the ship's C_T(eps) curve and w_T = w_T(eps*) w_P(beta_P) / w_P0."""

    name: ClassVar[str] = "four-quadrant"

    def thrust(self, mship, coefficients, u, n, w_P):
        """T [N] at u [m/s], n [1/s] and the wake fraction w_P [-] (``coefficients``: the four-quadrant set)."""
        ship = mship.ship
        w_T = _four_quadrant_wake(mship, coefficients, u, n, mship.propeller.wake_ratio(w_P))
        return four_quadrant_thrust(ship.propeller.C_T, u, n, rho=ship.rho, D_P=ship.propeller.D_P, w_T=w_T)

    def jet_loading(self, mship, coefficients, u, n, w_P):
        """u_P^2 8 K_T/(pi J^2) [m^2/s^2] for the MMG rudder's u_R, from the four-quadrant curve as
        C_T(eps) V_P^2 (8 K_T/(pi J^2) = C_T / sin^2 eps, (9.3))."""
        D_P = mship.ship.propeller.D_P
        w_T = _four_quadrant_wake(mship, coefficients, u, n, mship.propeller.wake_ratio(w_P))
        u_P = (1.0 - w_T) * u
        n_D = 0.7 * jnp.pi * n * D_P
        eps = loading_angle(u, n, D_P=D_P, w_T=w_T)
        return mship.ship.propeller.C_T(eps) * (u_P * u_P + n_D * n_D)


class MMGThrust(eqx.Module):
    """The MMG thrust, eq. (11)-(13): T = rho n^2 D_P^4 K_T(J_P), K_T = k_0 + k_1 J + k_2 J^2,
    J_P = u (1 - w_P) / (n D_P), written finite at n = 0 (module docstring); a first-quadrant fit.

    Attributes:
        k_0, k_1, k_2: the open-water polynomial's coefficients [-].
    """

    k_0: jax.Array
    k_1: jax.Array
    k_2: jax.Array
    name: ClassVar[str] = "mmg"

    def thrust(self, mship, coefficients, u, n, w_P):
        """T [N] from the polynomial at u [m/s], n [1/s] and the wake fraction w_P [-]."""
        rho, D_P = mship.ship.rho, mship.ship.propeller.D_P
        u_P = (1.0 - w_P) * u
        return rho * (self.k_0 * n * n * D_P**4 + self.k_1 * n * u_P * D_P**3 + self.k_2 * u_P * u_P * D_P**2)

    def jet_loading(self, mship, coefficients, u, n, w_P):
        """u_P^2 8 K_T / (pi J^2) = 8 K_T n^2 D_P^2 / pi [m^2/s^2]: the term under the MMG u_R root."""
        D_P = mship.ship.propeller.D_P
        u_P = (1.0 - w_P) * u
        K_T_n2 = self.k_0 * n * n + self.k_1 * n * u_P / D_P + self.k_2 * (u_P / D_P) ** 2
        return 8.0 * K_T_n2 * D_P * D_P / jnp.pi
