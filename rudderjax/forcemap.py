"""The main job: a four-quadrant force map of F_X, F_Y, F_Q over delta x eps* (beta = gamma = 0).

An operating point on the map is fixed by eps* and a reference speed: the propeller's resultant
speed V_ref = sqrt(u^2 + (0.7 pi n D_P)^2) is held at the value of the ship's reference point
(u_ref, n_ref), so that

    u = V_ref sin(eps*),   n = V_ref cos(eps*) / (0.7 pi D_P)                      (from (4.3))

eps* = 90 deg is the ship moving ahead at V_ref with the propeller stopped, 0 deg bollard pull ahead,
+-180 deg bollard pull astern, -90 deg moving astern with the propeller stopped.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from .coefficients import CoefficientsByUKC, _module_to_json
from .model import evaluate, select_coefficients
from .ship import Ship

__all__ = ["reference_speed", "operating_points", "force_map", "plot_force_map", "write_force_map"]


def reference_speed(ship: Ship) -> float:
    """V_ref = sqrt(u_ref^2 + (0.7 pi n_ref D_P)^2) [m/s]."""
    return float(np.hypot(ship.u_ref, 0.7 * np.pi * ship.n_ref * ship.propeller.D_P))


def operating_points(ship: Ship, eps_star_rad, V_ref=None):
    """(u [m/s], n [1/s]) on the constant-V_ref circle for apparent loading angles eps* [rad]."""
    V = reference_speed(ship) if V_ref is None else V_ref
    return V * jnp.sin(eps_star_rad), V * jnp.cos(eps_star_rad) / (0.7 * jnp.pi * ship.propeller.D_P)


def force_map(
    ship: Ship,
    coefficients=None,
    *,
    delta_deg=None,
    eps_star_deg=None,
    ukc: float = 1.0,
    torque_model: str = "5.3",
    V_ref: float | None = None,
) -> xr.Dataset:
    """Evaluate the model on the delta x eps* grid (beta = gamma = 0) and return an xarray Dataset.

    Args:
        ship, coefficients: as :func:`rudderjax.rudder_forces` (default: the ship's set at ``ukc``).
        delta_deg: rudder angles [deg] (default -35..35 every 1 deg).
        eps_star_deg: apparent loading angles [deg] (default -180..180 every 2 deg).
        ukc: under-keel clearance selecting the coefficient set.
        torque_model: "2.9", "5.3" or "5.12".
        V_ref: reference speed [m/s] (default from the ship's reference point).
    """
    delta_deg = np.arange(-35.0, 35.0 + 1e-9, 1.0) if delta_deg is None else delta_deg
    eps_star_deg = np.arange(-180.0, 180.0 + 1e-9, 2.0) if eps_star_deg is None else eps_star_deg
    coeffs = ship.coefficients if coefficients is None else coefficients
    c = select_coefficients(coeffs, ukc if isinstance(coeffs, CoefficientsByUKC) else None)
    V = reference_speed(ship) if V_ref is None else float(V_ref)
    delta_deg = np.asarray(delta_deg, float)
    eps_star_deg = np.asarray(eps_star_deg, float)
    u, n = operating_points(ship, jnp.deg2rad(eps_star_deg), V)

    def column(d):  # one rudder angle, all eps*: vmapped over delta below
        return evaluate(ship, c, u, 0.0, 0.0, n, d, torque_model=torque_model)

    out = jax.jit(jax.vmap(column))(jnp.deg2rad(jnp.asarray(delta_deg)))
    dims = ("delta", "eps_star")
    data = {
        "F_X": (out.F_X, "N", "longitudinal rudder force (x forward)"),
        "F_Y": (out.F_Y, "N", "lateral rudder force (y starboard)"),
        "F_Q": (out.F_Q, "N m", "rudder torque about the stock (positive reduces delta)"),
        "u_R": (out.flow_y.u_R, "m/s", "longitudinal inflow to the rudder (lateral-force set)"),
        "v_R": (out.flow_y.v_R, "m/s", "lateral inflow to the rudder (lateral-force set)"),
        "alpha": (np.rad2deg(out.flow_y.alpha), "deg", "inflow angle (lateral-force set)"),
        "beta_R": (np.rad2deg(out.flow_y.beta_R), "deg", "drift angle at the rudder (lateral-force set)"),
        "u_R_x": (out.flow_x.u_R, "m/s", "longitudinal inflow to the rudder (longitudinal-force set)"),
    }
    ds = xr.Dataset(
        {k: (dims, np.asarray(v), {"units": un, "long_name": ln}) for k, (v, un, ln) in data.items()},
        coords={
            "delta": (
                "delta",
                delta_deg,
                {"units": "deg", "long_name": "rudder angle (positive: trailing edge to port)"},
            ),
            "eps_star": (
                "eps_star",
                eps_star_deg,
                {"units": "deg", "long_name": "apparent propeller loading angle, eq. (4.3)"},
            ),
            "u": ("eps_star", np.asarray(u), {"units": "m/s", "long_name": "surge velocity"}),
            "n": ("eps_star", np.asarray(n), {"units": "1/s", "long_name": "propeller rate"}),
        },
        attrs={
            "title": f"rudderjax four-quadrant force map, {ship.name}",
            "ship": ship.name,
            "ship_source": ship.source,
            "ukc": float(ukc),
            "beta_deg": 0.0,
            "gamma_deg": 0.0,
            "V_ref_m_s": V,
            "V_ref_definition": (
                "sqrt(u^2 + (0.7 pi n D_P)^2) held constant; u = V_ref sin eps*, n = V_ref cos eps*/(0.7 pi D_P)"
            ),
            "torque_model": torque_model,
            "coefficients_json": json.dumps(_module_to_json(c)),
            "rudderjax_version": _version(),
            "conventions": "x forward, y starboard, z down; delta > 0 trailing edge to port; F_Q > 0 reduces delta",
        },
    )
    return ds


def _version():
    from . import __version__

    return __version__


def plot_force_map(ds: xr.Dataset, path):
    """Three contour panels (F_X, F_Y, F_Q) over eps* (x) and delta (y), quadrant boundaries marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), sharey=True, constrained_layout=True)
    for ax, name in zip(axes, ("F_X", "F_Y", "F_Q")):
        z = ds[name].values
        lim = float(np.nanmax(np.abs(z))) or 1.0
        cs = ax.contourf(ds.eps_star, ds.delta, z, levels=np.linspace(-lim, lim, 25), cmap="RdBu_r")
        ax.contour(ds.eps_star, ds.delta, z, levels=[0.0], colors="k", linewidths=0.8)
        fig.colorbar(cs, ax=ax, label=f"{name} [{ds[name].attrs['units']}]")
        for x in (-90, 0, 90):
            ax.axvline(x, color="0.2", lw=1.0, ls="--")
        for x, q in ((-135, "Q3"), (-45, "Q4"), (45, "Q1"), (135, "Q2")):
            ax.text(
                x,
                float(ds.delta.max()) * 0.92,
                q,
                ha="center",
                va="top",
                fontsize=11,
                weight="bold",
                bbox=dict(fc="white", ec="none", alpha=0.7),
            )
        ax.set_xlabel(r"apparent loading angle $\varepsilon^*$ [deg]")
        ax.set_title(ds[name].attrs["long_name"], fontsize=9)
        ax.set_xticks(np.arange(-180, 181, 45))
    axes[0].set_ylabel(r"rudder angle $\delta$ [deg]")
    fig.suptitle(
        f"{ds.attrs['ship']}: four-quadrant rudder forces, ukc {100 * ds.attrs['ukc']:.0f} %, "
        rf"$\beta=\gamma=0$, $V_{{ref}}$ = {ds.attrs['V_ref_m_s']:.3g} m/s, torque ({ds.attrs['torque_model']})"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def write_force_map(ds: xr.Dataset, out_dir) -> tuple[Path, Path]:
    """Write ``forcemap.nc`` and ``forcemap.png`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nc = out / "forcemap.nc"
    ds.to_netcdf(nc)
    png = plot_force_map(ds, out / "forcemap.png")
    return nc, png
