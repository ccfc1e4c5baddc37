"""Sensitivity studies: Jacobian maps of F_Y and F_Q with respect to every coefficient value.

``jacobian_map`` differentiates the force map with ``jax.jacfwd`` with respect to every tabulated
value (and the scalars eta and delta0) of a coefficient set, and shows *where in the four quadrants
each coefficient matters*: the information a test-campaign planner needs. Before differentiating,
every table is refined onto the union of its own knots and a uniform grid (``knot_step_deg``), which
leaves the model unchanged (the refined table interpolates the same piecewise-linear function) but
makes each knot local, so that a constant (null) table also shows where its value would be
identifiable.

Ranking. For parameter p and output F, the sensitivity index is

    S_p = rms_grid( dF/dtheta_p * s_p ) / rms_grid( F )

the relative change of F for a change s_p of the parameter, with s_p = max(|theta_p|, floor):
floor 0.05 for the centre-of-pressure and torque tables (chords, dimensionless torque), 1 deg for
delta0, and 0.05 for every other (dimensionless) coefficient.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from .coefficients import CoefficientsByUKC
from .forcemap.grid import grid_points, reference_speed
from .model import evaluate, select_coefficients
from .parameters import parameters, refine_tables
from .ship import Ship

__all__ = ["jacobian_map"]


def _floor(coefficient: str) -> float:
    """The smallest scale s_p of a parameter (module docstring): 1 deg for delta0, 0.05 otherwise."""
    return float(np.deg2rad(1.0)) if coefficient.endswith("delta0") else 0.05


def jacobian_map(
    ship: Ship,
    coefficients=None,
    *,
    delta,
    eps_star,
    beta=0.0,
    gamma=0.0,
    ukc: float = 1.0,
    torque_model: str = "5.3",
    knot_step_deg: float = 15.0,
    V_ref: float | None = None,
    max_entries: int = 60_000_000,
) -> xr.Dataset:
    """dF_Y/dtheta and dF_Q/dtheta over a delta x eps* x beta x gamma grid (angles in degrees), with ranking.

    Returns:
        Dataset with ``dF_Y_dtheta``, ``dF_Q_dtheta`` (param, delta, eps_star, beta, gamma), the forces,
        ``theta``, ``scale`` and the sensitivity indices ``S_F_Y``, ``S_F_Q`` per parameter, and
        ``rank_F_Y``, ``rank_F_Q`` (1 = most influential); the same per coefficient (root sum of squares
        over its knots) as ``S_F_Y_coefficient``, ``rank_F_Y_coefficient``, ...
    """
    coeffs = ship.coefficients if coefficients is None else coefficients
    c = refine_tables(select_coefficients(coeffs, ukc if isinstance(coeffs, CoefficientsByUKC) else None), knot_step_deg)
    theta, index, rebuild = parameters(c)
    names = index.names
    axes = {
        k: np.atleast_1d(np.asarray(v, float)) for k, v in dict(delta=delta, eps_star=eps_star, beta=beta, gamma=gamma).items()
    }
    shape = tuple(a.size for a in axes.values())
    if np.prod(shape) * theta.size * 2 > max_entries:
        raise ValueError(f"Jacobian of {np.prod(shape)} points x {theta.size} parameters is too large; use a coarser grid")
    V = reference_speed(ship) if V_ref is None else float(V_ref)
    d, e, b, g = (jnp.asarray(x.ravel()) for x in np.meshgrid(*(np.deg2rad(a) for a in axes.values()), indexing="ij"))
    u, v, r, n = grid_points(ship, e, b, g, V)

    def forces(th):
        out = evaluate(ship, rebuild(th), u, v, r, n, d, torque_model=torque_model)
        return jnp.stack([out.F_Y, out.F_Q])

    F = np.asarray(forces(theta))
    J = np.asarray(jax.jit(jax.jacfwd(forces))(theta))  # (2, points, params)
    th = np.asarray(theta)
    scale = np.array([max(abs(t), _floor(p.coefficient)) for t, p in zip(th, index.parameters)])
    dims = ("param", "delta", "eps_star", "beta", "gamma")
    ds = xr.Dataset(coords={"param": ("param", names), **{k: (k, a, {"units": "deg"}) for k, a in axes.items()}})
    for i, comp, unit in ((0, "F_Y", "N"), (1, "F_Q", "N m")):
        ds[f"d{comp}_dtheta"] = (
            dims,
            np.moveaxis(J[i], -1, 0).reshape((len(names), *shape)),
            {"units": f"{unit} per unit parameter"},
        )
        ds[comp] = (dims[1:], F[i].reshape(shape), {"units": unit})
        rms_F = np.sqrt(np.mean(F[i] ** 2)) or 1.0
        S = np.sqrt(np.mean((J[i] * scale[None, :]) ** 2, axis=0)) / rms_F
        ds[f"S_{comp}"] = ("param", S, {"long_name": f"sensitivity index of {comp}: rms(dF/dtheta * scale) / rms(F)"})
        ds[f"rank_{comp}"] = ("param", np.argsort(np.argsort(-S)) + 1)
    groups = [p.coefficient for p in index.parameters]
    order = list(dict.fromkeys(groups))
    ds = ds.assign_coords(coefficient=("coefficient", order), param_coefficient=("param", groups))
    for comp in ("F_Y", "F_Q"):
        S = ds[f"S_{comp}"].values
        G = np.array([np.sqrt(np.sum(S[np.array(groups) == gname] ** 2)) for gname in order])
        ds[f"S_{comp}_coefficient"] = (
            "coefficient",
            G,
            {"long_name": f"sensitivity of {comp} per coefficient (rss over its knots)"},
        )
        ds[f"rank_{comp}_coefficient"] = ("coefficient", np.argsort(np.argsort(-G)) + 1)
    ds["theta"] = ("param", th)
    ds["scale"] = ("param", scale)
    ds.attrs.update(ship=ship.name, torque_model=torque_model, V_ref_m_s=V, ukc=float(ukc), knot_step_deg=knot_step_deg)
    return ds
