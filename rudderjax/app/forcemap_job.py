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
from ..forcemap import nondimensional as nondimensional_map
from ..synthetic import with_null
from .plots import plot_force_map, save_figure

__all__ = ["force_map_2d", "write_force_map", "run_forcemap"]


def force_map_2d(
    ship,
    coefficients=None,
    *,
    delta=None,
    eps_star=None,
    ukc: float = 1.0,
    torque_model: str = "5.3",
    V_ref=None,
    history=None,
    max_points=None,
) -> xr.Dataset:
    """The delta x eps* map at beta = gamma = 0: ``force_map`` with two axes, the other three selected.

    Args:
        ship, coefficients: as :func:`rudderjax.forcemap.force_map` (default: the ship's set at ``ukc``).
        delta: rudder angles [deg] (default -35..35 every 1 deg).
        eps_star: apparent loading angles (4.3) [deg] (default -180..180 every 2 deg).
        ukc: under-keel clearance (fraction of draft) selecting the coefficient set.
        torque_model: "2.9", "5.3" or "5.12"; V_ref: reference speed [m/s] (default from the ship's reference point).
        history, max_points: as :func:`rudderjax.forcemap.force_map`.

    Returns:
        Dataset on (delta, eps_star) with the outputs and u, n, eps_star_paper; attrs as the force map's
        plus ukc, beta_deg = gamma_deg = 0.
    """
    delta = np.arange(-35.0, 35.0 + 1e-9, 1.0) if delta is None else delta
    eps_star = np.arange(-180.0, 180.0 + 1e-9, 2.0) if eps_star is None else eps_star
    ds = force_map(
        ship,
        coefficients,
        delta=delta,
        eps_star=eps_star,
        ukc=ukc,
        torque_model=torque_model,
        V_ref=V_ref,
        progress=False,
        history=history,
        max_points=max_points,
    )
    ds = ds.isel(ukc=0, beta=0, gamma=0).drop_vars(["v", "r", "beta_paper", "gamma_paper"])
    ds.attrs.update(ukc=float(ukc), beta_deg=0.0, gamma_deg=0.0)
    return ds


def write_force_map(ds: xr.Dataset, out_dir, *, fmt: str = "netcdf") -> tuple[Path, Path]:
    """Write a :func:`force_map_2d` map as ``forcemap.nc`` (``fmt="zarr"``: ``forcemap.zarr``, a Zarr store)
    and ``forcemap.png`` into ``out_dir``; returns both paths. With C_X, C_Y, C_Q in ``ds`` (from
    :func:`rudderjax.forcemap.nondimensional`) the figure draws those."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if fmt == "zarr":
        data = out / "forcemap.zarr"
        ds.to_zarr(data, mode="w", zarr_format=2)  # the format every Zarr reader takes
    elif fmt == "netcdf":
        data = out / "forcemap.nc"
        ds.to_netcdf(data)
    else:
        raise ValueError(f"fmt must be 'netcdf' or 'zarr', got {fmt!r}")
    names = ("C_X", "C_Y", "C_Q") if "C_Y" in ds else ("F_X", "F_Y", "F_Q")
    return data, save_figure(plot_force_map(ds, names=names), out / "forcemap.png", dpi=110)


def run_forcemap(
    ship,
    coefficients,
    *,
    delta,
    eps_star,
    ukc: float,
    torque_model: str,
    out_dir,
    echo=print,
    null=(),
    nondimensional: bool = False,
    fmt: str = "netcdf",
    history=None,
) -> tuple[xr.Dataset, list[Path]]:
    """The ``rudderjax forcemap`` job: compute the map, write both files into ``out_dir``, report the ranges
    through ``echo``.

    Args:
        ship, coefficients, delta, eps_star, ukc, torque_model: as :func:`force_map_2d`.
        out_dir: the folder to write (the command line passes its staging folder).
        echo: where the ranges are reported; null: coefficient names set to their null value
            (:func:`rudderjax.synthetic.with_null`); nondimensional: add and draw C_X, C_Y, C_Q;
        fmt: "netcdf" or "zarr"; history: the CF ``history`` attribute.

    Returns:
        The map and the files written.
    """
    if null:
        coefficients = with_null(ship, ship.coefficients if coefficients is None else coefficients, null)
    ds = force_map_2d(ship, coefficients, delta=delta, eps_star=eps_star, ukc=ukc, torque_model=torque_model, history=history)
    if null:
        ds.attrs["null_coefficients"] = " ".join(null)
    if nondimensional:
        ds = nondimensional_map(ds)
    files = list(write_force_map(ds, out_dir, fmt=fmt))
    for name in ("C_X", "C_Y", "C_Q") if nondimensional else ("F_X", "F_Y", "F_Q"):
        v = ds[name].values
        echo(f"  {name}: {v.min():+.4g} .. {v.max():+.4g} {ds[name].attrs['units']}")
    return ds, files
