"""Batch sweeps: force maps over delta x eps* x beta (x gamma x ukc) grids, chunked, sharded, streamed.

Operating points on a sweep grid
--------------------------------
A grid point is fixed by the reference speed V_ref and three angles. The propeller's speed
0.7 pi n D_P and the ship's speed along its course U_s share V_ref:

    U_s = V_ref sin(eps*),  0.7 pi n D_P = V_ref cos(eps*)
    u = U_s cos(beta),  v = -U_s sin(beta),  r = 2 u tan(gamma) / L_pp

so V_ref^2 = u^2 + v^2 + (0.7 pi n D_P)^2 is constant over the grid. At beta = gamma = 0 this is exactly
the paper's eps* (4.3) on the circle u^2 + (0.7 pi n D_P)^2 = V_ref^2 (the main force map); beta is
the paper's drift angle (2.1) whenever sin(eps*) > 0, and gamma its yaw angle (2.2) whenever u > 0
(at u = 0 the yaw angle is undefined and r = 0). For sin(eps*) < 0
the ship moves "backwards along the course" and the point equals (-eps*, beta + 180 deg): the full
eps* x beta product covers every state twice, so a user may restrict beta to [-90, 90] deg without
loss. The dataset stores the kinematic u, v, r, n and the paper's own eps* (4.3), beta (2.1) and
gamma (2.2) of every point, so nothing depends on remembering this rule. gamma must lie in
(-90, 90) deg.

Large grids are evaluated in fixed-size chunks (one compilation for all chunks), each chunk a
rectangular slab of the grid, with a progress bar; with ``out=`` every chunk is written to a netCDF
file as soon as it is computed, and an interrupted run resumes with ``resume=True``. Each chunk runs
through :func:`rudderjax.model.evaluate_grid` (the model as three compiled, vectorised stages, the
first of which, the kinematics, does not depend on delta and runs once per operating point);
chunks run on one thread per CPU core and are written in grid order. When more than one JAX device
is present, each chunk is sharded over all of them instead.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from ._misc import wrap_angle
from .coefficients import CoefficientsByUKC, _module_to_json
from .kinematics import apparent_loading_angle, drift_angle, yaw_angle
from .model import evaluate_grid, select_coefficients
from .ship import Ship

__all__ = ["grid_points", "force_map", "reference_speed", "OUTPUTS"]

OUTPUTS = {
    "F_X": ("N", "longitudinal rudder force (x forward)"),
    "F_Y": ("N", "lateral rudder force (y starboard)"),
    "F_Q": ("N m", "rudder torque about the stock (positive reduces delta)"),
    "u_R": ("m/s", "longitudinal inflow to the rudder (lateral-force coefficient set)"),
    "v_R": ("m/s", "lateral inflow to the rudder (lateral-force coefficient set)"),
    "alpha": ("deg", "inflow angle, eq. (2.3), wrapped to [-180, 180)"),
    "beta_R": ("deg", "drift angle at the rudder, eq. (2.5)"),
}
_AXES = ("ukc", "delta", "eps_star", "beta", "gamma")
_AXIS_ATTRS = {
    "ukc": ("1", "under-keel clearance, fraction of draft"),
    "delta": ("deg", "rudder angle (positive: trailing edge to port)"),
    "eps_star": ("deg", "loading angle of the grid: U_s = V_ref sin, 0.7 pi n D_P = V_ref cos (eq. (4.3) at beta = 0)"),
    "beta": ("deg", "drift angle of the grid: u = U_s cos, v = -U_s sin (eq. (2.1) for U_s > 0)"),
    "gamma": ("deg", "yaw angle of the grid: r = 2 u tan / L_pp (eq. (2.2) for u > 0)"),
}


def reference_speed(ship: Ship) -> float:
    """V_ref = sqrt(u_ref^2 + (0.7 pi n_ref D_P)^2) [m/s] of the ship's reference point."""
    return float(np.hypot(ship.u_ref, 0.7 * np.pi * ship.n_ref * ship.propeller.D_P))


def grid_points(ship: Ship, eps_star, beta, gamma, V_ref):
    """(u, v, r, n) of grid angles [rad] (broadcasting), as defined in the module docstring."""
    U_s = V_ref * jnp.sin(eps_star)
    u = U_s * jnp.cos(beta)
    v = -U_s * jnp.sin(beta)
    r = 2.0 * u * jnp.tan(gamma) / ship.L_pp
    n = V_ref * jnp.cos(eps_star) / (0.7 * jnp.pi * ship.propeller.D_P)
    return u, v, r, n


_OUTPUT_OF = {
    "F_X": lambda out: out.F_X,
    "F_Y": lambda out: out.F_Y,
    "F_Q": lambda out: out.F_Q,
    "u_R": lambda out: out.flow_y.u_R,
    "v_R": lambda out: out.flow_y.v_R,
    "alpha": lambda out: jnp.rad2deg(wrap_angle(out.flow_y.alpha)),
    "beta_R": lambda out: jnp.rad2deg(out.flow_y.beta_R),
}


CHUNK_POINTS = 1 << 17  # default points per chunk of a force map (the best of 2^14 to 2^19 measured)


def _make_kernel(torque_model, outputs):
    """kernel(ship, c, u, v, r, n, delta) -> {output: (D, M) array}: the model on every pair of the
    slab's D rudder angles and M operating points, as :func:`rudderjax.model.evaluate_grid`."""

    def kernel(ship, c, *points):
        out = evaluate_grid(ship, c, *points, torque_model=torque_model)
        return {k: _OUTPUT_OF[k](out) for k in outputs}

    return kernel


def _cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _slabs(shape, chunk_points):
    """Rectangular slabs of a C-ordered grid, each at most ``chunk_points`` points (at least one row)."""
    trailing = 1
    split = len(shape) - 1
    while split > 0 and trailing * shape[split] <= chunk_points:
        trailing *= shape[split]
        split -= 1
    group = max(1, min(chunk_points // trailing, shape[split]))
    slabs = []
    for lead in np.ndindex(*shape[:split]):
        for start in range(0, shape[split], group):
            stop = min(start + group, shape[split])
            slabs.append(tuple(slice(i, i + 1) for i in lead) + (slice(start, stop),) + (slice(None),) * (len(shape) - split - 1))
    return slabs, group * trailing


def _slab_shape(slab, shape) -> tuple:
    """The shape of the block ``slab`` (a tuple of slices, as from :func:`_slabs`) of a grid of ``shape``."""
    return tuple(len(range(*sl.indices(n))) for sl, n in zip(slab, shape))


def _grid_hash(meta: dict) -> str:
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:16]


class _Progress:
    def __init__(self, total, enabled):
        self.total, self.done, self.enabled, self.t0 = total, 0, enabled, time.perf_counter()
        self._bar = None
        if enabled:
            try:
                from tqdm.auto import tqdm

                self._bar = tqdm(total=total, unit="pt", unit_scale=True, desc="force map", file=sys.stderr)
            except ImportError:  # tqdm is a dependency; this keeps a stripped install working
                self._bar = None

    def update(self, k):
        self.done += k
        if self._bar is not None:
            self._bar.update(k)
        elif self.enabled:
            rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
            print(f"\rforce map: {self.done}/{self.total} points ({rate:.3g} pt/s)", end="", file=sys.stderr)

    def close(self):
        if self._bar is not None:
            self._bar.close()
        elif self.enabled:
            print(file=sys.stderr)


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
    progress: bool | None = None,
    outputs=tuple(OUTPUTS),
) -> xr.Dataset:
    """Evaluate the model on the Cartesian product of the given axes (angles in degrees).

    Args:
        ship: from :func:`rudderjax.load_ship`.
        coefficients: a :class:`Coefficients` (used for every ukc) or :class:`CoefficientsByUKC`
            (default ``ship.coefficients``).
        delta, eps_star, beta, gamma: grid axes [deg] (scalars or 1-D); see the module docstring.
        ukc: under-keel clearance(s) (default 1.0); one coefficient set per value.
        torque_model: "2.9", "5.3" or "5.12".
        V_ref: reference speed [m/s] (default :func:`reference_speed` of the ship).
        chunk_points: points per compiled chunk; the result does not depend on it.
        workers: chunks evaluated at the same time, each in its own thread (default: the CPU cores
            this process may use, with one JAX device; 1 when the chunks are sharded over several devices);
            results are written in grid order and do not depend on it.
        out: a netCDF path: chunks are streamed there and the returned Dataset reads from it.
        resume: continue an interrupted run into ``out`` (the grid and model must be the same).
        progress: show a progress bar (default: when the grid has more than one chunk).
        outputs: which of :data:`OUTPUTS` to keep.

    Returns:
        Dataset with dims (ukc, delta, eps_star, beta, gamma), the outputs, and the kinematic u, v, r,
        n and the paper's eps*, beta, gamma of every grid point; attributes record the ship, the
        coefficients, the torque model and the package version, so the map can be reproduced.
    """
    outputs = tuple(outputs)
    unknown = set(outputs) - set(OUTPUTS)
    if unknown:
        raise ValueError(f"unknown outputs {sorted(unknown)}; choose from {list(OUTPUTS)}")
    if not outputs:
        raise ValueError(f"outputs is empty; name at least one of {list(OUTPUTS)}")
    coeffs = ship.coefficients if coefficients is None else coefficients
    ukcs = np.atleast_1d(np.asarray(1.0 if ukc is None else ukc, float))
    axes = {
        "ukc": ukcs,
        "delta": np.atleast_1d(np.asarray(delta, float)),
        "eps_star": np.atleast_1d(np.asarray(eps_star, float)),
        "beta": np.atleast_1d(np.asarray(beta, float)),
        "gamma": np.atleast_1d(np.asarray(gamma, float)),
    }
    for name, a in axes.items():
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"axis {name!r} must be a finite scalar or 1-D array")
    if np.any(np.abs(axes["gamma"]) >= 90.0):
        raise ValueError("gamma must lie in (-90, 90) deg (r = 2 u tan(gamma) / L_pp)")
    sets = [select_coefficients(coeffs, u if isinstance(coeffs, CoefficientsByUKC) else None) for u in ukcs]
    V = reference_speed(ship) if V_ref is None else float(V_ref)
    shape = tuple(a.size for a in axes.values())
    total = math.prod(shape)
    grid_shape = shape[1:]
    slabs, chunk_size = _slabs(grid_shape, int(chunk_points))
    devices = jax.devices()
    # A slab is (some rudder angles) x (a block of the (eps*, beta, gamma) grid). Every slab is padded
    # to the same (D, M): one compilation, and M a multiple of 16 points per device, so that every point
    # goes through the vectorised loop body (never a scalar remainder loop) and chunked and unchunked
    # maps agree bit for bit.
    quantum = 16 * len(devices)
    d_pad = max(_slab_shape(sl, grid_shape)[0] for sl in slabs)
    m_pad = max(math.prod(_slab_shape(sl, grid_shape)[1:]) for sl in slabs)
    m_pad = -(-m_pad // quantum) * quantum
    sharding = None
    if len(devices) > 1:
        mesh = jax.sharding.Mesh(np.array(devices), ("points",))
        sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("points"))
    kernel = _make_kernel(torque_model, outputs)
    set_json = [_module_to_json(s) for s in sets]

    meta = {
        "ship": ship.name,
        "ship_source": ship.source,
        "torque_model": torque_model,
        "V_ref_m_s": V,
        "axes": {k: v.tolist() for k, v in axes.items()},
        "coefficients": set_json,
        "outputs": list(outputs),
        "chunk_size": chunk_size,
        "slabs": len(slabs),
    }
    attrs = {
        "title": f"rudderjax force map, {ship.name}",
        "ship": ship.name,
        "ship_source": ship.source,
        "torque_model": torque_model,
        "V_ref_m_s": V,
        "kinematics": "U_s = V_ref sin eps*, n = V_ref cos eps*/(0.7 pi D_P), u = U_s cos beta, v = -U_s sin beta, "
        "r = 2 u tan gamma / L_pp",
        "coefficients_json": json.dumps({f"{u:g}": j for u, j in zip(ukcs, set_json)}),
        "rudderjax_version": _version(),
        "conventions": "x forward, y starboard, z down; delta > 0 trailing edge to port; F_Q > 0 reduces delta",
        "grid_hash": _grid_hash(meta),
    }

    kin = _kinematics(ship, axes, V)
    writer = _NetCDFWriter(out, axes, outputs, attrs, len(slabs), resume, kin) if out is not None else None
    results = None if writer else {k: np.empty(total) for k in outputs}  # flat, C order; reshaped at the end
    show = (len(slabs) * len(ukcs) > 1) if progress is None else progress
    bar = _Progress(total, show)
    rad = {k: np.deg2rad(axes[k]) for k in ("delta", "eps_star", "beta", "gamma")}
    if workers is None:
        workers = 1 if sharding is not None else _cores()

    uvrn = [np.asarray(kin[k][1]) for k in ("u", "v", "r", "n")]  # on the (eps*, beta, gamma) grid

    def run(c, slab):
        # u, v, r, n do not depend on delta: the slab's block of the kinematic grid, once
        pts = [x[slab[1:]] for x in uvrn]
        d = rad["delta"][slab[0]]
        m = pts[0].size
        flat = [np.pad(x.ravel(), (0, m_pad - m), mode="edge") for x in pts]
        d_flat = np.pad(d, (0, d_pad - d.size), mode="edge")
        if sharding is not None:
            flat = [jax.device_put(f, sharding) for f in flat]
        res = kernel(ship, c, *flat, d_flat)
        # the slab's (D, M) block of each output (v_R does not depend on delta and comes back (1, M))
        return (d.size, *pts[0].shape), {k: np.broadcast_to(np.asarray(res[k]), (d_pad, m_pad))[: d.size, :m] for k in outputs}

    def finish(iu, slab, index, future):
        shape, block = future.result()
        if writer:
            writer.write(iu, slab, {k: b.reshape(shape) for k, b in block.items()}, index)
        else:
            # a slab is one index on the leading axes, a range on one axis and whole trailing axes:
            # a contiguous range of the C-ordered grid, written with one copy through a view (the
            # result is flat, so the range is a 1-D slice and its reshape is always a view)
            start = iu * math.prod(grid_shape)
            start += np.ravel_multi_index([sl.indices(n)[0] for sl, n in zip(slab, grid_shape)], grid_shape)
            for k in outputs:
                d, m = block[k].shape
                results[k][start : start + d * m].reshape(d, m)[...] = block[k]
        bar.update(math.prod(shape))

    pending = deque()  # chunks in flight, finished in grid order: at most `workers` held in memory
    try:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            try:
                for iu, c in enumerate(sets):
                    for js, slab in enumerate(slabs):
                        index = iu * len(slabs) + js
                        if writer and writer.done(index):
                            bar.update(math.prod(_slab_shape(slab, grid_shape)))
                            continue
                        pending.append((iu, slab, index, pool.submit(run, c, slab)))
                        if len(pending) >= workers:
                            finish(*pending.popleft())
                while pending:
                    finish(*pending.popleft())
            except BaseException:
                for *_, future in pending:  # chunks not started are dropped; running ones finish unwritten
                    future.cancel()
                raise
    finally:
        bar.close()
        if writer:
            writer.close()
    if writer:
        on_disk = xr.open_dataset(out)
        ds = on_disk.set_coords(list(kin))
        ds.set_close(on_disk.close)  # closing the returned dataset releases the file
        return ds
    return _dataset(axes, {k: v.reshape(shape) for k, v in results.items()}, attrs, kin)


@jax.jit
def _grid_kinematics(ship, e, b, g, V):
    """(u, v, r, n) of the grid angles and the paper's eps* (4.3), beta (2.1), gamma (2.2) [deg]."""
    u, v, r, n = grid_points(ship, e, b, g, V)
    n = jnp.broadcast_to(n, u.shape)
    es = apparent_loading_angle(u, n, D_P=ship.propeller.D_P)
    return u, v, r, n, *(jnp.rad2deg(a) for a in (es, drift_angle(u, v), yaw_angle(u, r, L_pp=ship.L_pp)))


def _kinematics(ship, axes, V):
    e, b, g = np.meshgrid(*(np.deg2rad(axes[k]) for k in ("eps_star", "beta", "gamma")), indexing="ij")
    u, v, r, n, es, be, ga = (np.asarray(x) for x in _grid_kinematics(ship, e, b, g, V))
    dims = ("eps_star", "beta", "gamma")
    return {
        "u": (dims, u, {"units": "m/s", "long_name": "surge velocity"}),
        "v": (dims, v, {"units": "m/s", "long_name": "sway velocity (positive to starboard)"}),
        "r": (dims, r, {"units": "rad/s", "long_name": "yaw rate (positive bow to starboard)"}),
        "n": (dims, n, {"units": "1/s", "long_name": "propeller rate"}),
        "eps_star_paper": (dims, es, {"units": "deg", "long_name": "apparent loading angle, eq. (4.3)"}),
        "beta_paper": (dims, be, {"units": "deg", "long_name": "drift angle, eq. (2.1)"}),
        "gamma_paper": (dims, ga, {"units": "deg", "long_name": "yaw angle, eq. (2.2)"}),
    }


def _dataset(axes, results, attrs, kin):
    coords = {k: (k, axes[k], {"units": _AXIS_ATTRS[k][0], "long_name": _AXIS_ATTRS[k][1]}) for k in _AXES}
    data = {k: (_AXES, results[k], {"units": OUTPUTS[k][0], "long_name": OUTPUTS[k][1]}) for k in results}
    return xr.Dataset(data, coords={**coords, **kin}, attrs=attrs)


class _NetCDFWriter:
    """Streams slabs into a netCDF4 file; records finished chunks so that a run can resume."""

    def __init__(self, path, axes, outputs, attrs, n_slabs, resume, kin):
        import netCDF4

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        n_chunks = n_slabs * axes["ukc"].size
        self.n_slabs = n_slabs
        if resume and self.path.exists():
            self.nc = netCDF4.Dataset(self.path, "a")
            if getattr(self.nc, "grid_hash", None) != attrs["grid_hash"]:
                self.nc.close()
                raise ValueError(f"{self.path}: cannot resume: it holds a different grid or model (grid_hash differs)")
            return
        self.nc = netCDF4.Dataset(self.path, "w", format="NETCDF4")
        for k in _AXES:
            self.nc.createDimension(k, axes[k].size)
            var = self.nc.createVariable(k, "f8", (k,))
            var[:] = axes[k]
            var.units, var.long_name = _AXIS_ATTRS[k]
        for k in outputs:
            chunks = _nc_chunks([axes[a].size for a in _AXES])
            var = self.nc.createVariable(k, "f8", _AXES, zlib=False, chunksizes=chunks, fill_value=np.nan)
            var.units, var.long_name = OUTPUTS[k]
        for k, (dims, value, var_attrs) in kin.items():
            var = self.nc.createVariable(k, "f8", dims)
            var[:] = value
            for a, text in var_attrs.items():
                setattr(var, a, text)
        self.nc.createDimension("chunk", n_chunks)
        done = self.nc.createVariable("chunk_done", "i1", ("chunk",))
        done[:] = 0
        done.long_name = "1 where the chunk of the sweep has been written (for resume)"
        for key, value in attrs.items():
            setattr(self.nc, key, value)
        self.nc.sync()

    def done(self, index):
        return bool(self.nc["chunk_done"][index])

    def write(self, iu, slab, block, index):
        for k, v in block.items():
            self.nc[k][(slice(iu, iu + 1), *slab)] = v[None]
        self.nc["chunk_done"][index] = 1
        self.nc.sync()

    def close(self):
        self.nc.close()


def _nc_chunks(shape):
    """netCDF chunk shape: whole trailing axes while the chunk stays below 2^19 values (4 MiB)."""
    chunks = [1] * len(shape)
    for i in reversed(range(len(shape))):
        chunks[i] = max(1, min(shape[i], (1 << 19) // math.prod(chunks)))
        if chunks[i] < shape[i]:
            break
    return chunks


def _version():
    from . import __version__

    return __version__
