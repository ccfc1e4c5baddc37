"""The main job, ``rudderjax forcemap``: the four-quadrant map of F_X, F_Y, F_Q over delta x eps* at beta = gamma = 0.

The map is :func:`rudderjax.forcemap.force_map` on a delta x eps* grid at one ukc, with beta = gamma = 0
selected: on it u = V_ref sin(eps*), n = V_ref cos(eps*) / (0.7 pi D_P) (from (4.3)), V_ref held at the
value of the ship's reference point (u_ref, n_ref). It is written as ``forcemap.nc`` and ``forcemap.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ..forcemap import force_map
from .plots import plot_force_map, save_figure

__all__ = ["force_map_2d", "write_force_map", "run_forcemap"]


def force_map_2d(
    ship, coefficients=None, *, delta=None, eps_star=None, ukc: float = 1.0, torque_model: str = "5.3", V_ref=None
) -> xr.Dataset:
    """The delta x eps* map at beta = gamma = 0: ``force_map`` with two axes, the other three selected.

    Args:
        ship, coefficients: as :func:`rudderjax.forcemap.force_map` (default: the ship's set at ``ukc``).
        delta: rudder angles [deg] (default -35..35 every 1 deg).
        eps_star: apparent loading angles (4.3) [deg] (default -180..180 every 2 deg).
        ukc: under-keel clearance (fraction of draft) selecting the coefficient set.
        torque_model: "2.9", "5.3" or "5.12"; V_ref: reference speed [m/s] (default from the ship's reference point).

    Returns:
        Dataset on (delta, eps_star) with the outputs and u, n, eps_star_paper; attrs as the force map's
        plus ukc, beta_deg = gamma_deg = 0.
    """
    delta = np.arange(-35.0, 35.0 + 1e-9, 1.0) if delta is None else delta
    eps_star = np.arange(-180.0, 180.0 + 1e-9, 2.0) if eps_star is None else eps_star
    ds = force_map(
        ship, coefficients, delta=delta, eps_star=eps_star, ukc=ukc, torque_model=torque_model, V_ref=V_ref, progress=False
    )
    ds = ds.isel(ukc=0, beta=0, gamma=0).drop_vars(["v", "r", "beta_paper", "gamma_paper"])
    ds.attrs.update(ukc=float(ukc), beta_deg=0.0, gamma_deg=0.0)
    return ds


def write_force_map(ds: xr.Dataset, out_dir) -> tuple[Path, Path]:
    """Write a :func:`force_map_2d` map as ``forcemap.nc`` and ``forcemap.png`` into ``out_dir``; returns both paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nc = out / "forcemap.nc"
    ds.to_netcdf(nc)
    return nc, save_figure(plot_force_map(ds), out / "forcemap.png", dpi=110)


def run_forcemap(ship, coefficients, *, delta, eps_star, ukc: float, torque_model: str, out_dir, echo=print) -> xr.Dataset:
    """The ``rudderjax forcemap`` job: compute the map, write both files, report the ranges through ``echo``."""
    echo(f"rudderjax forcemap: {ship.name}, {np.size(delta)} rudder angles x {np.size(eps_star)} loading angles, ukc {ukc}")
    ds = force_map_2d(ship, coefficients, delta=delta, eps_star=eps_star, ukc=ukc, torque_model=torque_model)
    nc, png = write_force_map(ds, out_dir)
    echo(f"wrote {nc}\nwrote {png}")
    for name in ("F_X", "F_Y", "F_Q"):
        v = ds[name].values
        echo(f"  {name}: {v.min():+.4g} .. {v.max():+.4g} {ds[name].attrs['units']}")
    return ds
