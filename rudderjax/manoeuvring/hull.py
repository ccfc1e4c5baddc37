"""Hull forces of the MMG standard method (Yasukawa & Yoshimura 2015, eq. (7)-(9)), two published forms.

Axes are the ship's, origin amidships (model.md): u forward, v_m to starboard, r bow to starboard.
With U = sqrt(u^2 + v_m^2), v' = v_m / U and r' = r L_pp / U, the MMG standard (v'-r') form is

    X_H = 1/2 rho L_pp d U^2 (-R'_0 + X'_vv v'^2 + X'_vr v' r' + X'_rr r'^2 + X'_vvvv v'^4)          (8)
    Y_H = 1/2 rho L_pp d U^2 (Y'_v v' + Y'_r r' + Y'_vvv v'^3 + Y'_vvr v'^2 r' + Y'_vrr v' r'^2 + Y'_rrr r'^3)
    N_H = 1/2 rho L_pp^2 d U^2 (N'_v v' + N'_r r' + N'_vvv v'^3 + N'_vvr v'^2 r' + N'_vrr v' r'^2 + N'_rrr r'^3)

:class:`Hull`. The drift-angle (beta-r') form of Yoshimura's SIMMAN 2008 analysis, in which the
centripetal added-mass terms are folded into two coefficients ("X'_betar - m'_y", "Y'_r - m'_x"), is
:class:`HullBetaR`; it returns the forces of the MMG standard equations of motion (the folded terms
taken out again with the ship's added masses), so both forms go into the same equations.

The MMG polynomials describe ahead motion. Two guards make them finite everywhere: U in the
denominators of v' and r' has a floor of 1e-6 sqrt(g L_pp) (no effect at any manoeuvring speed),
and the resistance changes sign with u through tanh(u / u_s), u_s = 1e-3 sqrt(g L_pp) (exactly 1 for
u > 0.02 sqrt(g L_pp); needed only when a crash stop reaches u = 0).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._numerics import as_real

__all__ = ["Hull", "HullBetaR", "nondimensional_motion"]

_G = 9.81


def nondimensional_motion(u, v, r, L_pp):
    """U^2 [m^2/s^2], v' and r' [-] with the floored U of the module docstring, and the resistance sign."""
    U2 = u * u + v * v
    floor = 1e-6 * jnp.sqrt(_G * L_pp)
    U_safe = jnp.sqrt(U2 + floor * floor)
    sign = jnp.tanh(u / (1e-3 * jnp.sqrt(_G * L_pp)))
    return U2, v / U_safe, r * L_pp / U_safe, sign


class Hull(eqx.Module):
    """MMG standard hull derivatives (v'-r' form), eq. (8); X', Y' by 1/2 rho L d U^2, N' by 1/2 rho L^2 d U^2.

    Attributes:
        R0: resistance coefficient R'_0 of straight running (with the rudder at 0, without propeller).
        X_vv, X_vr, X_rr, X_vvvv; Y_v, Y_r, Y_vvv, Y_vvr, Y_vrr, Y_rrr; N_v, N_r, N_vvv, N_vvr, N_vrr,
        N_rrr: the derivatives [-].
    """

    R0: jax.Array
    X_vv: jax.Array
    X_vr: jax.Array
    X_rr: jax.Array
    X_vvvv: jax.Array
    Y_v: jax.Array
    Y_r: jax.Array
    Y_vvv: jax.Array
    Y_vvr: jax.Array
    Y_vrr: jax.Array
    Y_rrr: jax.Array
    N_v: jax.Array
    N_r: jax.Array
    N_vvv: jax.Array
    N_vvr: jax.Array
    N_vrr: jax.Array
    N_rrr: jax.Array

    def forces(self, u, v, r, *, L_pp, d, rho, m_x, m_y):
        """(X_H, Y_H, N_H) [N, N, N m] at u, v_m [m/s], r [rad/s], eq. (8). ``m_x``, ``m_y`` are unused here."""
        del m_x, m_y
        U2, vp, rp, sign = nondimensional_motion(u, v, r, L_pp)
        q = 0.5 * rho * L_pp * d * U2
        X = -self.R0 * sign + self.X_vv * vp**2 + self.X_vr * vp * rp + self.X_rr * rp**2 + self.X_vvvv * vp**4
        Y = (
            self.Y_v * vp
            + self.Y_r * rp
            + self.Y_vvv * vp**3
            + self.Y_vvr * vp**2 * rp
            + self.Y_vrr * vp * rp**2
            + self.Y_rrr * rp**3
        )
        N = (
            self.N_v * vp
            + self.N_r * rp
            + self.N_vvv * vp**3
            + self.N_vvr * vp**2 * rp
            + self.N_vrr * vp * rp**2
            + self.N_rrr * rp**3
        )
        return q * X, q * Y, q * L_pp * N


class HullBetaR(eqx.Module):
    """Drift-angle form (Yoshimura, SIMMAN 2008): polynomials in beta = atan2(-v_m, u) and r', the
    centripetal added-mass terms folded in (``X_br`` is X'_betar - m'_y, ``Y_r`` is Y'_r - m'_x).

    X'_H = X'_0 u'^2 + X'_bb b^2 + X_br b r' + X'_rr r'^2 + X'_bbbb b^4; Y'_H and N'_H the cubic
    polynomials in (b, r') with the same names as :class:`Hull` (b for v). :meth:`forces` adds
    -m_y v r to X and +m_x u r to Y, which turns the folded-in forces into those of the MMG standard
    equations of motion (whose left side carries (m + m_y) v r and (m + m_x) u r): the motion is then
    exactly that of the source's own equations, whatever added masses are used.
    """

    X0: jax.Array
    X_bb: jax.Array
    X_br: jax.Array
    X_rr: jax.Array
    X_bbbb: jax.Array
    Y_b: jax.Array
    Y_r: jax.Array
    Y_bbb: jax.Array
    Y_bbr: jax.Array
    Y_brr: jax.Array
    Y_rrr: jax.Array
    N_b: jax.Array
    N_r: jax.Array
    N_bbb: jax.Array
    N_bbr: jax.Array
    N_brr: jax.Array
    N_rrr: jax.Array

    def forces(self, u, v, r, *, L_pp, d, rho, m_x, m_y):
        """(X_H, Y_H, N_H) [N, N, N m] of the MMG standard equations at u, v_m [m/s], r [rad/s]."""
        U2, vp, rp, sign = nondimensional_motion(u, v, r, L_pp)
        # beta = atan2(-v, u) = -asin(v') for u > 0; the form is used ahead only (like its captive tests)
        b = -jnp.arcsin(jnp.clip(vp, -1.0, 1.0))
        up2 = jnp.maximum(1.0 - vp * vp, 0.0)  # u'^2
        q = 0.5 * rho * L_pp * d * U2
        X = self.X0 * up2 * sign + self.X_bb * b**2 + self.X_br * b * rp + self.X_rr * rp**2 + self.X_bbbb * b**4
        Y = (
            self.Y_b * b
            + self.Y_r * rp
            + self.Y_bbb * b**3
            + self.Y_bbr * b**2 * rp
            + self.Y_brr * b * rp**2
            + self.Y_rrr * rp**3
        )
        N = (
            self.N_b * b
            + self.N_r * rp
            + self.N_bbb * b**3
            + self.N_bbr * b**2 * rp
            + self.N_brr * b * rp**2
            + self.N_rrr * rp**3
        )
        return q * X - m_y * v * r, q * Y + m_x * u * r, q * L_pp * N


def make_hull(form: str, values: dict):
    """A :class:`Hull` (``form="v-r"``) or :class:`HullBetaR` (``"beta-r"``) from a dict of floats."""
    cls = {"v-r": Hull, "beta-r": HullBetaR}[form]
    return cls(**{k: as_real(v) for k, v in values.items()})
