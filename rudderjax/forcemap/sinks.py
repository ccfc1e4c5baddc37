"""Where the chunks of a force map go: into memory (an xarray Dataset) or into a netCDF file.

Both sinks have one interface: ``done(chunk) -> bool`` (already held: skip it), ``write(chunk, block)``
(``block``: {output: (D, M) array} of the chunk's rudder angles x operating points), ``close()`` and
``dataset() -> xarray.Dataset``; both return the same Dataset (dims ukc, delta, eps_star, beta, gamma;
the outputs; u, v, r, n and the paper's angles as coordinates; the provenance of :func:`dataset_attrs`).

:class:`NetCDFSink` is the one place outside ``rudderjax.app`` that writes a file: a map larger than
memory has to be written chunk by chunk as it is computed, with a record of the finished chunks so
that an interrupted run resumes (the force map's data product, not a report).
"""

from __future__ import annotations

import json
import math
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import xarray as xr

from .grid import AXES, AXIS_ATTRS, OUTPUTS
from .plan import ChunkPlan, grid_hash

__all__ = ["package_version", "dataset_attrs", "MemorySink", "NetCDFSink"]


def package_version() -> str:
    """The installed rudderjax version ("0+unknown" in a source tree that is not installed)."""
    try:
        return version("rudderjax")
    except PackageNotFoundError:
        return "0+unknown"


def dataset_attrs(ship, torque_model: str, V_ref: float, axes: dict, set_json: list, outputs, plan: ChunkPlan) -> dict:
    """The Dataset's attributes: ship, coefficients (JSON, per ukc), torque model, version, and a hash of the grid.

    Args:
        ship: the ship; torque_model: "2.9", "5.3" or "5.12"; V_ref: reference speed [m/s];
        axes: the grid axes; set_json: each ukc's coefficient set as JSON-ready dicts;
        outputs: the outputs kept; plan: the chunk plan (its layout enters ``grid_hash``, so a
            resume with another chunk size is refused).
    """
    meta = {
        "ship": ship.name,
        "ship_source": ship.source,
        "torque_model": torque_model,
        "V_ref_m_s": V_ref,
        "axes": {k: v.tolist() for k, v in axes.items()},
        "coefficients": set_json,
        "outputs": list(outputs),
        "chunk_size": plan.chunk_size,
        "slabs": len(plan.slabs),
    }
    return {
        "title": f"rudderjax force map, {ship.name}",
        "ship": ship.name,
        "ship_source": ship.source,
        "torque_model": torque_model,
        "V_ref_m_s": V_ref,
        "kinematics": "U_s = V_ref sin eps*, n = V_ref cos eps*/(0.7 pi D_P), u = U_s cos beta, v = -U_s sin beta, "
        "r = 2 u tan gamma / L_pp",
        "coefficients_json": json.dumps({f"{u:g}": j for u, j in zip(axes["ukc"], set_json)}),
        "rudderjax_version": package_version(),
        "conventions": "x forward, y starboard, z down; delta > 0 trailing edge to port; F_Q > 0 reduces delta",
        "grid_hash": grid_hash(meta),
    }


class MemorySink:
    """Holds the map in memory: one flat C-ordered array per output, reshaped into a Dataset at the end."""

    def __init__(self, axes: dict, outputs, attrs: dict, kinematics: dict):
        self.axes, self.attrs, self.kinematics = axes, attrs, kinematics
        self.shape = tuple(axes[k].size for k in AXES)
        self.results = {k: np.empty(math.prod(self.shape)) for k in outputs}

    def done(self, chunk) -> bool:
        return False

    def write(self, chunk, block: dict) -> None:
        # a slab is a contiguous range of the C-ordered grid: one copy through a view (the result is
        # flat, so the range is a 1-D slice and its reshape is always a view)
        for k, b in block.items():
            d, m = b.shape
            self.results[k][chunk.offset : chunk.offset + d * m].reshape(d, m)[...] = b

    def close(self) -> None:
        pass

    def dataset(self) -> xr.Dataset:
        coords = {k: (k, self.axes[k], {"units": AXIS_ATTRS[k][0], "long_name": AXIS_ATTRS[k][1]}) for k in AXES}
        attrs = {k: {"units": OUTPUTS[k][0], "long_name": OUTPUTS[k][1]} for k in self.results}
        data = {k: (AXES, v.reshape(self.shape), attrs[k]) for k, v in self.results.items()}
        return xr.Dataset(data, coords={**coords, **self.kinematics}, attrs=self.attrs)


class NetCDFSink:
    """Streams chunks into a netCDF4 file; records finished chunks (``chunk_done``) so that a run can resume.

    Args:
        path: the file; axes, outputs, attrs, kinematics: as :class:`MemorySink`;
        n_chunks: chunks of the plan; resume: append to an existing file of the same ``grid_hash``.
    """

    def __init__(self, path, axes: dict, outputs, attrs: dict, kinematics: dict, n_chunks: int, resume: bool):
        import netCDF4

        self.path = Path(path)
        self.kinematics = kinematics
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume and self.path.exists():
            self.nc = netCDF4.Dataset(self.path, "a")
            if getattr(self.nc, "grid_hash", None) != attrs["grid_hash"]:
                self.nc.close()
                raise ValueError(f"{self.path}: cannot resume: it holds a different grid or model (grid_hash differs)")
            return
        self.nc = netCDF4.Dataset(self.path, "w", format="NETCDF4")
        self._create(axes, outputs, attrs, kinematics, n_chunks)

    def _create(self, axes, outputs, attrs, kinematics, n_chunks):
        for k in AXES:
            self.nc.createDimension(k, axes[k].size)
            var = self.nc.createVariable(k, "f8", (k,))
            var[:] = axes[k]
            var.units, var.long_name = AXIS_ATTRS[k]
        for k in outputs:
            chunks = _nc_chunks([axes[a].size for a in AXES])
            var = self.nc.createVariable(k, "f8", AXES, zlib=False, chunksizes=chunks, fill_value=np.nan)
            var.units, var.long_name = OUTPUTS[k]
        for k, (dims, value, var_attrs) in kinematics.items():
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

    def done(self, chunk) -> bool:
        return bool(self.nc["chunk_done"][chunk.index])

    def write(self, chunk, block: dict) -> None:
        iu = chunk.set_index
        for k, v in block.items():
            self.nc[k][(slice(iu, iu + 1), *chunk.slab)] = v.reshape(chunk.shape)[None]
        self.nc["chunk_done"][chunk.index] = 1
        self.nc.sync()

    def close(self) -> None:
        self.nc.close()

    def dataset(self) -> xr.Dataset:
        """The file as a Dataset (lazily read); closing the Dataset releases the file."""
        on_disk = xr.open_dataset(self.path)
        ds = on_disk.set_coords(list(self.kinematics))
        ds.set_close(on_disk.close)
        return ds


def _nc_chunks(shape):
    """netCDF chunk shape: whole trailing axes while the chunk stays below 2^19 values (4 MiB)."""
    chunks = [1] * len(shape)
    for i in reversed(range(len(shape))):
        chunks[i] = max(1, min(shape[i], (1 << 19) // math.prod(chunks)))
        if chunks[i] < shape[i]:
            break
    return chunks
