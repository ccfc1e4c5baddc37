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

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr
from jax.flatten_util import ravel_pytree

from .coefficients import Coefficients, CoefficientsByUKC, InflowCoefficients, TorqueCoefficients
from .model import evaluate, select_coefficients
from .ship import Ship
from .sweep import grid_points, reference_speed
from .tables import Table

__all__ = ["refine_tables", "parameters", "with_parameters", "jacobian_map"]

_SCALARS = ("eta", "delta0")


def refine_tables(c: Coefficients, knot_step_deg: float = 15.0) -> Coefficients:
    """The same model with every table's knots refined to include a uniform grid every ``knot_step_deg``."""
    grid = np.deg2rad(np.arange(-180.0, 180.0, knot_step_deg))

    def refine(t):
        if not isinstance(t, Table):
            return t
        k = np.union1d(np.asarray(t.knots), grid)
        k = k[np.concatenate([[True], np.diff(k) > 1e-9])]  # merge knots that coincide up to rounding
        return Table(knots=k, values=np.asarray(t(k)))

    return jax.tree_util.tree_map(refine, c, is_leaf=lambda x: isinstance(x, Table))


def _paths(c: Coefficients):
    """(name, getter) of every parameter: table values and the scalars eta, delta0."""
    out = [("w_T", lambda x: x.w_T.values)]
    for direction in ("longitudinal", "lateral"):
        for f in dataclasses.fields(InflowCoefficients):
            if f.name in _SCALARS:
                out.append((f"{direction}.{f.name}", lambda x, d=direction, n=f.name: getattr(getattr(x, d), n)))
            else:
                out.append((f"{direction}.{f.name}", lambda x, d=direction, n=f.name: getattr(getattr(x, d), n).values))
    for f in dataclasses.fields(TorqueCoefficients):
        out.append((f"torque.{f.name}", lambda x, n=f.name: getattr(x.torque, n).values))
    return out


def parameters(c: Coefficients):
    """Flat parameter vector, per-entry names (with the knot in degrees) and a rebuild function."""
    paths = _paths(c)
    values = [jnp.asarray(get(c)) for _, get in paths]
    flat, unravel = ravel_pytree(values)
    names = []
    for (name, _get), v in zip(paths, values):
        table = _table_of(c, name)
        if table is None:
            names.append(name)
        else:
            names.extend(f"{name}@{k:+.0f}deg" for k in table.knots_deg())
        assert v.size == (1 if table is None else len(table.knots))
    return flat, names, lambda theta: with_parameters(c, unravel(theta))


def _parameter_groups(names) -> dict:
    """Coefficient ("lateral.K_m", "w_T", "lateral.eta", ...) -> indices of its entries in ``names``
    (as :func:`parameters` names them: a table's knots in order, or one scalar)."""
    groups = {}
    for i, nm in enumerate(names):
        groups.setdefault(nm.split("@")[0], []).append(i)
    return groups


def _table_of(c, name):
    obj = c
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj if isinstance(obj, Table) else None


def with_parameters(c: Coefficients, values) -> Coefficients:
    """``c`` with the parameter arrays (in the order of :func:`parameters`) replaced."""
    getters = [get for _, get in _paths(c)]
    return eqx.tree_at(lambda x: [g(x) for g in getters], c, list(values))


def _floor(name):
    if name.startswith("torque."):
        return 0.05
    if name.endswith("delta0"):
        return float(np.deg2rad(1.0))
    return 0.05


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
    theta, names, rebuild = parameters(c)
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
    scale = np.array([max(abs(t), _floor(nm.split("@")[0])) for t, nm in zip(th, names)])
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
    groups = [nm.split("@")[0] for nm in names]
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
