# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Sweeps and sensitivity
#
# A four-quadrant force map over delta x eps* x beta with the sweep engine (chunked, streamed to
# netCDF), the zeta sensitivity of the paper's Fig. 7, K_m back-computed at bollard pull (Fig. 5 style)
# and the Jacobian maps that show where in the four quadrants each coefficient matters: which tests of a
# captive campaign inform which coefficient.

# %%
# %matplotlib inline
import os
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import rudderjax as rj
from rudderjax.app import plots

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"  # coarser grids (the test suite sets it)
ship = rj.load_ship("kcs")
step = 10.0 if SMALL else 2.0  # grid step [deg]

# %% [markdown]
# ## The four-quadrant map, streamed to netCDF in chunks
#
# With `out=` every chunk is written to the netCDF file as soon as it is computed (an interrupted run
# continues with `resume=True`) and the returned Dataset reads from that file. Here the file goes to a
# temporary folder; in your own work give it a path of your choice. The same map from the command line:
# `rudderjax sweep` with a sweep file (`docs/guides/sweeps.md`).

# %%
with tempfile.TemporaryDirectory() as tmp:
    streamed = rj.force_map(
        ship,
        delta=np.linspace(-35, 35, 3 if SMALL else 15),
        eps_star=np.arange(-180, 180.1, step),
        beta=np.linspace(-180, 180, 9 if SMALL else 37),
        out=Path(tmp) / "sweep_map.nc",
        chunk_points=4096,
        progress=False,
    )
    ds = streamed.load()  # read it into memory before the folder goes
    streamed.close()
    print(sorted(p.name for p in Path(tmp).iterdir()))
print(ds.F_Y.dims, ds.F_Y.shape, "points:", ds.F_Y.size)

# the grid equals the pointwise model
pt = ds.isel(ukc=0, delta=1, eps_star=5, beta=2, gamma=0)
f = rj.rudder_forces(ship, u=float(pt.u), v=float(pt.v), r=float(pt.r), n=float(pt.n), delta=float(pt.delta))
print("F_Y grid", float(pt.F_Y), "N, pointwise", float(f.F_Y), "N")
np.testing.assert_allclose(float(pt.F_Y), float(f.F_Y), rtol=1e-12)

# %% [markdown]
# Top row: F_X, F_Y, F_Q over eps* x delta at beta = 0; bottom row: over eps* x beta at the delta nearest
# 20 deg (`plot_sweep(ds, delta_for_beta=...)` chooses it).

# %%
plots.plot_sweep(ds)[1.0]

# %% [markdown]
# ## Fig. 7: the factor (4.20) against zeta
#
# With increasing eps* the inflow becomes more sensitive to zeta; at bollard pull (eps* = 0) zeta has
# no effect (4.15): a bollard-pull test cannot tell zeta, tests at speed can.

# %%
f7 = rj.studies.fig7(ship, eps_star_deg=[0.0, 10.0, 30.0])
for e in f7.eps_star.values:
    v = f7.factor.sel(eps_star=e).values
    print(
        f"eps* = {e:4.0f} deg: factor from {v.min():.4f} to {v.max():.4f} "
        f"over zeta in [{f7.zeta.values[0]:.1f}, {f7.zeta.values[-1]:.1f}]"
    )
plots.plot_fig7(f7)

# %% [markdown]
# ## K_m from the lateral force at bollard pull (4.17), Fig. 5 style
#
# On the model's own forces the back-computation recovers the K_m table exactly (the test of the
# method); give `rj.studies.km_from_bollard_pull` measured bollard-pull forces to see what the tank says.

# %%
km = rj.studies.km_bollard_study(ship, delta_deg=np.arange(-35, 35.1, step / 2), n=[3.0, 6.0, -6.0])
print("K_m back-computed (median):", float(np.nanmedian(km.K_m_back.values)), "table:", float(km.K_m_table.values[0]))
plots.plot_km_bollard(km)

# %% [markdown]
# ## Where each coefficient matters: Jacobian maps and a ranking
#
# `rj.jacobian_map` gives dF_Y/d theta and dF_Q/d theta for every parameter theta (each knot of each
# table, and the scalars) over the grid, scaled by a typical size of theta, and ranks the parameters.

# %%
jac = rj.jacobian_map(ship, delta=np.arange(-35, 35.1, 2 * step), eps_star=np.arange(-180, 180.1, 2 * step))
print(jac.S_F_Y_coefficient.to_series().sort_values(ascending=False).head(8))
plots.plot_sensitivity(jac, component="F_Y")
