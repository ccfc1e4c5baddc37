"""The main job: a four-quadrant force map of F_X, F_Y, F_Q over delta x eps* (beta = gamma = 0).

An operating point on the map is fixed by eps* and a reference speed: the propeller's resultant
speed V_ref = sqrt(u^2 + (0.7 pi n D_P)^2) is held at the value of the ship's reference point
(u_ref, n_ref), so that

    u = V_ref sin(eps*),   n = V_ref cos(eps*) / (0.7 pi D_P)                      (from (4.3))

eps* = 90 deg is the ship moving ahead at V_ref with the propeller stopped, 0 deg bollard pull ahead,
+-180 deg bollard pull astern, -90 deg moving astern with the propeller stopped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from .app.plots import plot_force_map
from .ship import Ship
from .sweep import force_map as sweep_force_map
from .sweep import grid_points, reference_speed

__all__ = ["reference_speed", "operating_points", "force_map", "plot_force_map", "write_force_map"]


def operating_points(ship: Ship, eps_star_rad, V_ref=None):
    """(u [m/s], n [1/s]) on the constant-V_ref circle for apparent loading angles eps* [rad]."""
    u, _, _, n = grid_points(ship, eps_star_rad, 0.0, 0.0, reference_speed(ship) if V_ref is None else V_ref)
    return u, n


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
    """The delta x eps* map at beta = gamma = 0 (a :func:`rudderjax.sweep.force_map` with two axes).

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
    ds = sweep_force_map(
        ship,
        coefficients,
        delta=delta_deg,
        eps_star=eps_star_deg,
        ukc=ukc,
        torque_model=torque_model,
        V_ref=V_ref,
        progress=False,
    )
    ds = ds.isel(ukc=0, beta=0, gamma=0).drop_vars(["v", "r", "beta_paper", "gamma_paper"])
    ds.attrs.update(ukc=float(ukc), beta_deg=0.0, gamma_deg=0.0)
    return ds


def _version():
    from . import __version__

    return __version__


def write_force_map(ds: xr.Dataset, out_dir) -> tuple[Path, Path]:
    """Write ``forcemap.nc`` and ``forcemap.png`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nc = out / "forcemap.nc"
    ds.to_netcdf(nc)
    png = plot_force_map(ds, out / "forcemap.png")
    return nc, png
