"""The chunk plan of a force map: which rectangular slabs of the grid are evaluated, padded how, and how one is evaluated.

A slab is (some rudder angles) x (a block of the (eps*, beta, gamma) grid) at one ukc: one index on the
leading axes, a range on one axis and whole trailing axes, so it is a contiguous range of the
C-ordered grid. Every slab is padded to the same (D, M): one compilation for all chunks, and M a
multiple of 16 points per device, so that every point goes through the vectorised loop body (never a
scalar remainder loop) and chunked and unchunked maps agree bit for bit. With more than one JAX device
each chunk is sharded over all of them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import wrap_angle
from ..model import evaluate_grid

__all__ = ["CHUNK_POINTS", "Chunk", "ChunkPlan", "plan_chunks", "slabs", "grid_hash", "slab_evaluator"]

CHUNK_POINTS = 1 << 17  # default points per chunk of a force map (the best of 2^14 to 2^19 measured)

_OUTPUT_OF = {
    "F_X": lambda out: out.F_X,
    "F_Y": lambda out: out.F_Y,
    "F_Q": lambda out: out.F_Q,
    "u_R": lambda out: out.flow_y.u_R,
    "v_R": lambda out: out.flow_y.v_R,
    "alpha": lambda out: jnp.rad2deg(wrap_angle(out.flow_y.alpha)),
    "beta_R": lambda out: jnp.rad2deg(out.flow_y.beta_R),
}


@dataclasses.dataclass(frozen=True)
class Chunk:
    """One unit of work: slab ``slab`` of the (delta, eps*, beta, gamma) grid at coefficient set ``set_index``.

    Attributes:
        index: position in the plan (grid order; the resume record of a netCDF sink).
        set_index: index on the ukc axis.
        slab: a tuple of slices, one per axis of the (delta, eps*, beta, gamma) grid.
        shape: the slab's block shape; points: its number of points.
        offset: where the block starts in the C-ordered (ukc, delta, eps*, beta, gamma) grid.
    """

    index: int
    set_index: int
    slab: tuple
    shape: tuple
    points: int
    offset: int


@dataclasses.dataclass(frozen=True)
class ChunkPlan:
    """The slabs of a grid (see the module docstring) and the padded (D, M) every one is evaluated at."""

    grid_shape: tuple  # (delta, eps*, beta, gamma)
    n_sets: int  # ukc values
    slabs: tuple
    chunk_size: int  # points per slab, at most
    d_pad: int
    m_pad: int
    sharding: object = None  # a NamedSharding over every device, or None with one device

    @property
    def n_chunks(self) -> int:
        return self.n_sets * len(self.slabs)

    @property
    def total_points(self) -> int:
        return self.n_sets * math.prod(self.grid_shape)

    def chunks(self):
        """The chunks in grid order: ukc outermost, then the slabs."""
        per_set = math.prod(self.grid_shape)
        for iu in range(self.n_sets):
            for js, slab in enumerate(self.slabs):
                shape = slab_shape(slab, self.grid_shape)
                start = np.ravel_multi_index([sl.indices(n)[0] for sl, n in zip(slab, self.grid_shape)], self.grid_shape)
                yield Chunk(iu * len(self.slabs) + js, iu, slab, shape, math.prod(shape), iu * per_set + int(start))


def slabs(shape, chunk_points):
    """Rectangular slabs of a C-ordered grid, each at most ``chunk_points`` points (at least one row)."""
    trailing = 1
    split = len(shape) - 1
    while split > 0 and trailing * shape[split] <= chunk_points:
        trailing *= shape[split]
        split -= 1
    group = max(1, min(chunk_points // trailing, shape[split]))
    out = []
    for lead in np.ndindex(*shape[:split]):
        for start in range(0, shape[split], group):
            stop = min(start + group, shape[split])
            out.append(tuple(slice(i, i + 1) for i in lead) + (slice(start, stop),) + (slice(None),) * (len(shape) - split - 1))
    return out, group * trailing


def slab_shape(slab, shape) -> tuple:
    """The shape of the block ``slab`` (a tuple of slices, as from :func:`slabs`) of a grid of ``shape``."""
    return tuple(len(range(*sl.indices(n))) for sl, n in zip(slab, shape))


def plan_chunks(shape, chunk_points: int, devices) -> ChunkPlan:
    """The plan of a (ukc, delta, eps*, beta, gamma) grid of ``shape`` in chunks of at most ``chunk_points`` points."""
    grid_shape = tuple(shape[1:])
    slab_list, chunk_size = slabs(grid_shape, int(chunk_points))
    quantum = 16 * len(devices)
    d_pad = max(slab_shape(sl, grid_shape)[0] for sl in slab_list)
    m_pad = max(math.prod(slab_shape(sl, grid_shape)[1:]) for sl in slab_list)
    m_pad = -(-m_pad // quantum) * quantum
    sharding = None
    if len(devices) > 1:
        mesh = jax.sharding.Mesh(np.array(devices), ("points",))
        sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("points"))
    return ChunkPlan(grid_shape, int(shape[0]), tuple(slab_list), chunk_size, d_pad, m_pad, sharding)


def grid_hash(meta: dict) -> str:
    """A short digest of everything that fixes the numbers and the chunk layout (a resume must match it)."""
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:16]


def slab_evaluator(ship, sets, kinematics: dict, delta_deg, plan: ChunkPlan, torque_model: str, outputs):
    """evaluate(chunk) -> {output: (D, M) array}: the model on every pair of the chunk's D rudder angles and
    M operating points, through :func:`rudderjax.model.evaluate_grid`.

    Args:
        ship: the ship; sets: one coefficient set per ukc; kinematics: from
            :func:`rudderjax.forcemap.grid.grid_kinematics`; delta_deg: the delta axis [deg];
        plan: the chunk plan; torque_model: "2.9", "5.3" or "5.12"; outputs: names from ``OUTPUTS``.
    """
    uvrn = [np.asarray(kinematics[k][1]) for k in ("u", "v", "r", "n")]  # on the (eps*, beta, gamma) grid
    delta_rad = np.deg2rad(delta_deg)

    def evaluate(chunk: Chunk):
        slab = chunk.slab
        # u, v, r, n do not depend on delta: the slab's block of the kinematic grid, once
        pts = [x[slab[1:]] for x in uvrn]
        d = delta_rad[slab[0]]
        m = pts[0].size
        flat = [np.pad(x.ravel(), (0, plan.m_pad - m), mode="edge") for x in pts]
        d_flat = np.pad(d, (0, plan.d_pad - d.size), mode="edge")
        if plan.sharding is not None:
            flat = [jax.device_put(f, plan.sharding) for f in flat]
        out = evaluate_grid(ship, sets[chunk.set_index], *flat, d_flat, torque_model=torque_model)
        res = {k: _OUTPUT_OF[k](out) for k in outputs}
        # the slab's (D, M) block of each output (v_R does not depend on delta and comes back (1, M))
        return {k: np.broadcast_to(np.asarray(res[k]), (plan.d_pad, plan.m_pad))[: d.size, :m] for k in outputs}

    return evaluate
