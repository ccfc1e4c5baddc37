"""The force map: the model on the Cartesian product of ukc x delta x eps* x beta x gamma, in phases.

validate the axes -> plan the chunks -> the operating points of the grid -> a sink (memory or netCDF)
-> run the chunks on a thread per core -> the Dataset. See :mod:`rudderjax.forcemap` for the grid.
"""

from __future__ import annotations

import math

import jax
import xarray as xr

from ..coefficient_files import to_json as coefficients_to_json
from ..coefficients import CoefficientsByUKC
from ..model import select_coefficients
from ..ship import Ship
from .executor import Progress, cores, run_chunks
from .grid import OUTPUTS, check_outputs, grid_axes, grid_kinematics, grid_size, reference_speed
from .plan import CHUNK_POINTS, plan_chunks, slab_evaluator
from .sinks import MemorySink, dataset_attrs, open_sink

__all__ = ["force_map"]


def force_map(
    ship: Ship,
    coefficients=None,
    *,
    delta,
    eps_star,
    beta=0.0,
    gamma=0.0,
    ukc=None,
    torque_model: str = "5.3",
    V_ref: float | None = None,
    chunk_points: int = CHUNK_POINTS,
    workers: int | None = None,
    out=None,
    resume: bool = False,
    progress=None,
    outputs=tuple(OUTPUTS),
    max_points: int | None = None,
    history: str | None = None,
) -> xr.Dataset:
    """Evaluate the model on the Cartesian product of the given axes (angles in degrees).

    Args:
        ship: from :func:`rudderjax.load_ship`.
        coefficients: a :class:`Coefficients` (used for every ukc) or :class:`CoefficientsByUKC`
            (default ``ship.coefficients``).
        delta, eps_star, beta, gamma: grid axes [deg] (scalars or 1-D); see :mod:`rudderjax.forcemap`.
        ukc: under-keel clearance(s), fraction of draft (default 1.0); one coefficient set per value.
        torque_model: "2.9", "5.3" or "5.12".
        V_ref: reference speed [m/s] (default :func:`rudderjax.forcemap.grid.reference_speed` of the ship).
        chunk_points: points per compiled chunk; the result does not depend on it.
        workers: chunks evaluated at the same time, each in its own thread (default: the CPU cores
            this process may use, with one JAX device; 1 when the chunks are sharded over several devices);
            results are written in grid order and do not depend on it.
        out: a netCDF path, or a Zarr store (a path ending in ``.zarr``; needs ``rudderjax[zarr]``):
            chunks are streamed there and the returned Dataset reads from it (lazily; dask arrays for Zarr).
        resume: continue an interrupted run into ``out`` (the grid, model and chunk size must be the same).
        progress: True for a progress bar, False for none, or a callable ``progress(points_done, total)``
            called after every chunk (an exception it raises stops the map; default: a bar when the grid
            has more than one chunk).
        outputs: which of :data:`OUTPUTS` to keep.
        max_points: refuse a grid of more points than this (a ValueError before anything is built or
            written; None: no limit).
        history: the CF ``history`` attribute (default: the time and the rudderjax version).

    Returns:
        Dataset with dims (ukc, delta, eps_star, beta, gamma), the outputs, and the kinematic u, v, r,
        n and the paper's eps*, beta, gamma of every grid point; attributes record the ship, the
        coefficients, the torque model and the package version, so the map can be reproduced.
    """
    outputs = check_outputs(outputs)
    coeffs = ship.coefficients if coefficients is None else coefficients
    axes = grid_axes(ukc=ukc, delta=delta, eps_star=eps_star, beta=beta, gamma=gamma)
    points = grid_size(axes)
    if max_points is not None and points > max_points:
        shape = " x ".join(str(a.size) for a in axes.values())
        raise ValueError(f"the grid has {shape} = {points:,} points, more than max_points = {max_points:,}")
    sets = [select_coefficients(coeffs, u if isinstance(coeffs, CoefficientsByUKC) else None) for u in axes["ukc"]]
    V = reference_speed(ship) if V_ref is None else float(V_ref)
    if not (math.isfinite(V) and V > 0):
        raise ValueError(f"V_ref must be a finite speed > 0 [m/s], got {V!r} (a map at V_ref = 0 is zero everywhere)")
    plan = plan_chunks(tuple(a.size for a in axes.values()), int(chunk_points), jax.devices())
    attrs = dataset_attrs(ship, torque_model, V, axes, [coefficients_to_json(s) for s in sets], outputs, plan)
    if history is not None:
        attrs["history"] = history

    kinematics = grid_kinematics(ship, axes, V)
    if out is not None:
        sink = open_sink(out, axes, outputs, attrs, kinematics, plan.n_chunks, resume)
    else:
        sink = MemorySink(axes, outputs, attrs, kinematics)
    evaluate = slab_evaluator(ship, sets, kinematics, axes["delta"], plan, torque_model, outputs)
    if workers is None:
        workers = 1 if plan.sharding is not None else cores()
    show = (plan.n_chunks > 1) if progress is None else progress
    run_chunks(plan.chunks(), evaluate, sink, workers=workers, progress=Progress(plan.total_points, show))
    return sink.dataset()
