"""Studies of the paper: the zeta sensitivity of Fig. 7 (4.20) and K_m at bollard pull of Fig. 5 (4.17)."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import xarray as xr

from .coefficients import CoefficientsByUKC
from .inflow import inflow_components
from .kinematics import loading_angle
from .model import evaluate, select_coefficients
from .ship import Ship

__all__ = ["inflow_factor_4_20", "fig7", "km_from_bollard_pull", "km_bollard_study"]


def inflow_factor_4_20(zeta, eps, *, K_m, eta, C_T):
    """The dimensionless factor (4.20) of the first-quadrant inflow, u_R = factor * V_P:

    zeta sqrt(eta [(1 - K_m/zeta) sin eps + K_m/zeta sqrt(sin^2 eps + C_T)]^2 + (1 - eta) sin^2 eps),

    computed as u_R / V_P from :func:`rudderjax.inflow.inflow_components` (the model's own code).
    """
    s, c = jnp.sin(eps), jnp.cos(eps)
    u_R0, u_RP = inflow_components(s, c / (0.7 * jnp.pi), D_P=1.0, w_T=0.0, zeta=zeta, K_m=K_m, C_T=C_T)
    return jnp.sqrt(eta * u_RP**2 + (1 - eta) * u_R0**2)


def fig7(ship: Ship, coefficients=None, *, eps_star_deg=(10.0, 30.0), zeta=None, ukc=1.0, delta_deg=0.0) -> xr.Dataset:
    """Fig. 7: the factor (4.20) against zeta at given eps* (first quadrant), with the ship's K_m(delta),
    eta and C_T(eps); eps follows from eps* with the ship's w_T(eps*)."""
    coeffs = ship.coefficients if coefficients is None else coefficients
    c = select_coefficients(coeffs, ukc if isinstance(coeffs, CoefficientsByUKC) else None)
    zeta = np.linspace(0.2, 2.0, 91) if zeta is None else np.asarray(zeta, float)
    es = np.deg2rad(np.asarray(eps_star_deg, float))
    if np.any((es < 0) | (es > np.pi / 2)):
        raise ValueError("Fig. 7 is a first-quadrant study: eps* must lie in [0, 90] deg")
    w_T = c.w_T(es)
    eps = loading_angle(jnp.sin(es), jnp.cos(es) / (0.7 * jnp.pi), D_P=1.0, w_T=w_T)
    K_m = c.lateral.K_m(np.deg2rad(delta_deg))
    C_T = ship.propeller.C_T(eps)
    factor = inflow_factor_4_20(zeta[None, :], eps[:, None], K_m=K_m, eta=c.lateral.eta, C_T=C_T[:, None])
    return xr.Dataset(
        {"factor": (("eps_star", "zeta"), np.asarray(factor), {"long_name": "dimensionless factor of eq. (4.20)"})},
        coords={
            "eps_star": ("eps_star", np.asarray(eps_star_deg, float), {"units": "deg"}),
            "zeta": ("zeta", zeta),
            "eps": ("eps_star", np.rad2deg(np.asarray(eps)), {"units": "deg", "long_name": "loading angle (4.2)"}),
        },
        attrs={"ship": ship.name, "K_m": float(K_m), "eta": float(c.lateral.eta), "ukc": float(ukc)},
    )


def km_from_bollard_pull(F_Y, delta_deg, n, *, ship: Ship, eta, C_L=None):
    """K_m back-computed from a lateral force at bollard pull (u = v = r = 0) by inverting (4.17).

    With v_R = 0, F_Y = 1/2 rho A_R C_L(alpha) u_R |u_R| (2.8), which gives u_R; then (4.15)
    u_R = 0.7 pi n D_P K_m sqrt(eta C_T) for n > 0, and (4.16) u_R = 0.7 pi n D_P (1 - K_m) sqrt(eta |C_T|)
    for n < 0. For n > 0 this is (4.17). Where F_Y and C_L have signs that give no real K_m, or C_L is 0,
    the result is NaN (the scatter near the zero crossing of the lateral force in the paper's Fig. 5).

    Args:
        F_Y: lateral force at bollard pull [N]; delta_deg: rudder angle [deg]; n: propeller rate [1/s];
        ship: the ship; eta: the lateral-force eta; C_L: C_L at the inflow angle (default C_L(delta)).
    """
    delta = np.deg2rad(np.asarray(delta_deg, float))
    n = np.asarray(n, float)
    # the tables in NumPy (xp=np): the inversion runs no small eager JAX programs
    C_L = ship.rudder.open_water.C_L(delta, xp=np) if C_L is None else np.asarray(C_L)
    C_T = np.abs(ship.propeller.C_T(np.where(n >= 0, 0.0, np.pi), xp=np))
    with np.errstate(invalid="ignore", divide="ignore"):
        u_R_sq = np.asarray(F_Y) / (0.5 * float(ship.rho) * float(ship.rudder.A_R) * C_L)  # u_R |u_R|
        u_R = np.sign(u_R_sq) * np.sqrt(np.abs(u_R_sq))
        jet = u_R / (0.7 * np.pi * n * float(ship.propeller.D_P) * np.sqrt(eta * C_T))
    jet = np.where(np.isfinite(jet) & (jet > 0), jet, np.nan)
    return np.where(n >= 0, jet, 1.0 - jet)


@eqx.filter_jit
def _bollard_arrays(ship, c, delta, n):
    """F_Y at bollard pull over delta [rad] x n [1/s], C_L at the inflow angle and the K_m(delta) table:
    one compiled program (the command line's persistent cache then serves it whole)."""
    f = evaluate(ship, c, 0.0, 0.0, 0.0, n[None, :], delta[:, None])
    # the bollard-pull K_m is that of the point's own delta + delta0 + beta_R = alpha (beta_R = 0 here)
    return f.F_Y, ship.rudder.open_water.C_L(f.flow_y.alpha), c.lateral.K_m(delta)


def km_bollard_study(ship: Ship, coefficients=None, *, delta_deg, n, ukc=1.0) -> xr.Dataset:
    """Fig. 5 style: model F_Y at bollard pull over delta x n, and K_m back-computed from it with (4.17).

    On the model's own forces this recovers the K_m(delta) table exactly (the test of the method);
    run :func:`km_from_bollard_pull` on measured forces to see what the data say.
    """
    coeffs = ship.coefficients if coefficients is None else coefficients
    c = select_coefficients(coeffs, ukc if isinstance(coeffs, CoefficientsByUKC) else None)
    d = np.asarray(delta_deg, float)
    nn = np.asarray(n, float)
    F_Y, C_L, K_m_table = (np.asarray(x) for x in _bollard_arrays(ship, c, np.deg2rad(d), nn))
    K_m = km_from_bollard_pull(F_Y, d[:, None], nn[None, :], ship=ship, eta=float(c.lateral.eta), C_L=C_L)
    return xr.Dataset(
        {
            "F_Y": (("delta", "n"), F_Y, {"units": "N"}),
            "K_m_back": (("delta", "n"), K_m, {"long_name": "K_m from (4.17)"}),
            "K_m_table": ("delta", K_m_table, {"long_name": "model K_m(delta)"}),
        },
        coords={"delta": ("delta", d, {"units": "deg"}), "n": ("n", nn, {"units": "1/s"})},
        attrs={"ship": ship.name, "ukc": float(ukc)},
    )
