"""Force maps: the model over delta x eps* x beta (x gamma x ukc) grids, chunked, sharded, streamed.

Operating points on a grid
--------------------------
A grid point is fixed by the reference speed V_ref and three angles. The propeller's speed
0.7 pi n D_P and the ship's speed along its course U_s share V_ref
(:func:`rudderjax.forcemap.grid.grid_points`):

    U_s = V_ref sin(eps*),  0.7 pi n D_P = V_ref cos(eps*)
    u = U_s cos(beta),  v = -U_s sin(beta),  r = 2 u tan(gamma) / L_pp

so V_ref^2 = u^2 + v^2 + (0.7 pi n D_P)^2 is constant over the grid. At beta = gamma = 0 this is exactly
the paper's eps* (4.3) on the circle u^2 + (0.7 pi n D_P)^2 = V_ref^2 (the main force map: select
beta = gamma = 0 of ``force_map(ship, delta=..., eps_star=...)``); beta is the paper's drift angle (2.1)
whenever sin(eps*) > 0, and gamma its yaw angle (2.2) whenever u > 0 (at u = 0 the yaw angle is
undefined and r = 0). For sin(eps*) < 0 the ship moves "backwards along the course" and the point
equals (-eps*, beta + 180 deg): the full eps* x beta product covers every state twice, so a user may
restrict beta to [-90, 90] deg without loss. The dataset stores the kinematic u, v, r, n and the
paper's own eps* (4.3), beta (2.1) and gamma (2.2) of every point, so nothing depends on remembering
this rule. gamma must lie in (-90, 90) deg. eps* = 90 deg is the ship moving ahead at V_ref with the
propeller stopped, 0 deg bollard pull ahead, +-180 deg bollard pull astern, -90 deg moving astern with
the propeller stopped.

How a map is evaluated
----------------------
- :mod:`~rudderjax.forcemap.grid`: the axes, the outputs, the operating point of every grid point;
- :mod:`~rudderjax.forcemap.plan`: fixed-size chunks, each a rectangular slab of the grid (one
  compilation for all chunks), evaluated by :func:`rudderjax.model.evaluate_grid` (the kinematics,
  which do not depend on delta, once per operating point); sharded when more than one JAX device is present;
- :mod:`~rudderjax.forcemap.executor`: one thread per CPU core, results in grid order, a progress bar,
  cancel on error;
- :mod:`~rudderjax.forcemap.sinks`: in memory (an xarray Dataset) or a netCDF file written chunk by
  chunk as it is computed, so that an interrupted run resumes with ``resume=True``, or a Zarr store;
- :mod:`~rudderjax.forcemap.engine`: :func:`force_map`, the phases in order.
"""

from .engine import force_map as force_map
from .grid import OUTPUTS as OUTPUTS
from .grid import nondimensional as nondimensional
from .grid import operating_points as operating_points
from .plan import CHUNK_POINTS as CHUNK_POINTS

__all__ = ["force_map", "OUTPUTS", "CHUNK_POINTS", "operating_points", "nondimensional"]
