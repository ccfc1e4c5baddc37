"""Write the notebooks (no stored outputs) from the cell sources below: python scripts/make_notebooks.py.

Each notebook reads RUDDERJAX_NOTEBOOK_SMALL=1 (set by the test suite) to run at a small size.
"""

from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1] / "notebooks"

QUICKSTART = [
    (
        "md",
        """# rudderjax quick start

The four-quadrant rudder force and torque model of Delefortrie et al. for the KCS: a few operating
points, the four-quadrant force map and a gradient. Conventions: x forward, y starboard, z down;
delta > 0 trailing edge to port; F_Q > 0 acts to reduce delta (see the README).""",
    ),
    (
        "code",
        """import os
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import rudderjax as rj

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"
ship = rj.load_ship("kcs")
print(ship.name, "L_pp =", float(ship.L_pp), "m, D_P =", float(ship.propeller.D_P), "m, C_T curve:", ship.propeller.C_T.name)""",
    ),
    ("md", "## A few operating points, one in each quadrant (delta = 15 deg, beta = gamma = 0)"),
    (
        "code",
        """points = {"Q1 ahead, propeller ahead": (0.64, 5.2), "Q2 ahead, propeller astern": (0.64, -5.2),
          "Q3 astern, propeller astern": (-0.3, -5.2), "Q4 astern, propeller ahead": (-0.3, 5.2),
          "bollard pull ahead": (0.0, 5.2)}
for name, (u, n) in points.items():
    f = rj.rudder_forces(ship, u=u, v=0.0, r=0.0, n=n, delta=15.0)
    print(f"{name:30s} u_R = {float(f.u_R):+.3f} m/s  F_X = {float(f.F_X):+.3f} N  "
          f"F_Y = {float(f.F_Y):+.3f} N  F_Q = {1000 * float(f.F_Q):+.2f} N mm  eps* = {np.rad2deg(float(f.eps_star)):+.1f} deg")""",
    ),
    ("md", "## The four-quadrant force map over delta x eps*"),
    (
        "code",
        """from rudderjax.forcemap import force_map, plot_force_map
step = 10.0 if SMALL else 2.0
ds = force_map(ship, delta_deg=np.arange(-35, 35.1, step / 2), eps_star_deg=np.arange(-180, 180.1, step))
plot_force_map(ds, "quickstart_forcemap.png")
print(ds.F_Y.sel(delta=10.0, method="nearest").to_series().iloc[::max(1, ds.eps_star.size // 8)])""",
    ),
    ("md", "## A gradient: the sensitivity of F_Y to the jet contraction and to the rudder angle"),
    (
        "code",
        """c = ship.coefficients[1.0]

def F_Y(c, delta_rad):
    return rj.evaluate(ship, c, 0.64, 0.0, 0.0, 5.2, delta_rad).F_Y

g_coeff, g_delta = jax.grad(F_Y, argnums=(0, 1))(c, jnp.deg2rad(15.3))
print("dF_Y/dK_m (lateral set)  =", float(g_coeff.lateral.K_m.values[0]), "N")
print("dF_Y/d eta (lateral set) =", float(g_coeff.lateral.eta), "N")
print("dF_Y/d delta             =", float(g_delta), "N/rad")
# check against a central difference (15.3 deg: between two knots of the 1-deg open-water table)
h = 1e-6
fd = (F_Y(c, jnp.deg2rad(15.3) + h) - F_Y(c, jnp.deg2rad(15.3) - h)) / (2 * h)
print("central difference       =", float(fd), "N/rad")
assert abs(float(fd) - float(g_delta)) < 1e-6 * abs(float(fd))""",
    ),
]


SWEEPS = [
    (
        "md",
        """# Sweeps and sensitivity

A four-quadrant force map over delta x eps* x beta with the sweep engine (chunked, streamed to netCDF),
the zeta sensitivity of the paper's Fig. 7, K_m back-computed at bollard pull (Fig. 5 style) and the
Jacobian maps that show where in the four quadrants each coefficient matters.""",
    ),
    (
        "code",
        """import os
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import rudderjax as rj
from rudderjax import plots, sensitivity, studies, sweep

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"
ship = rj.load_ship("kcs")
step = 10.0 if SMALL else 2.0""",
    ),
    ("md", "## The four-quadrant map, streamed to netCDF in chunks"),
    (
        "code",
        """ds = sweep.force_map(ship, delta=np.arange(-35, 35.1, step * 2.5), eps_star=np.arange(-180, 180.1, step),
                     beta=np.arange(-180, 180.1, 4 * step), out="sweep_map.nc", chunk_points=4096, progress=False)
print(ds.F_Y.dims, ds.F_Y.shape, "points:", ds.F_Y.size)
paths = plots.plot_sweep(ds, ".")
print("wrote", [str(p) for p in paths])
# the grid equals the pointwise model
pt = ds.isel(ukc=0, delta=1, eps_star=5, beta=2, gamma=0)
f = rj.rudder_forces(ship, u=float(pt.u), v=float(pt.v), r=float(pt.r), n=float(pt.n), delta=float(pt.delta))
print("F_Y grid", float(pt.F_Y), "pointwise", float(f.F_Y))
ds.close()""",
    ),
    (
        "md",
        """## Fig. 7: the factor (4.20) against zeta

With increasing eps* the inflow becomes more sensitive to zeta; at bollard pull (eps* = 0) zeta has no effect (4.15).""",
    ),
    (
        "code",
        """f7 = studies.fig7(ship, eps_star_deg=[0.0, 10.0, 30.0])
plots.plot_fig7(f7, "fig7.png")
for e in f7.eps_star.values:
    v = f7.factor.sel(eps_star=e).values
    print(f"eps* = {e:4.0f} deg: factor from {v.min():.4f} to {v.max():.4f} over zeta in [{f7.zeta.values[0]:.1f}, {f7.zeta.values[-1]:.1f}]")""",
    ),
    ("md", "## K_m from the lateral force at bollard pull (4.17), Fig. 5 style"),
    (
        "code",
        """km = studies.km_bollard_study(ship, delta_deg=np.arange(-35, 35.1, step / 2), n=[3.0, 6.0, -6.0])
plots.plot_km_bollard(km, "km_bollard.png")
print("K_m back-computed (median):", float(np.nanmedian(km.K_m_back.values)), "table:", float(km.K_m_table.values[0]))""",
    ),
    ("md", "## Where each coefficient matters: Jacobian maps and a ranking"),
    (
        "code",
        """jac = sensitivity.jacobian_map(ship, delta=np.arange(-35, 35.1, 2 * step), eps_star=np.arange(-180, 180.1, 2 * step))
plots.plot_sensitivity(jac, "sensitivity_F_Y.png", component="F_Y")
rank = jac.S_F_Y_coefficient.to_series().sort_values(ascending=False)
print(rank.head(8))""",
    ),
]


def write(name, cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell(s) if k == "md" else nbformat.v4.new_code_cell(s) for k, s in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    ROOT.mkdir(exist_ok=True)
    nbformat.write(nb, ROOT / name)


if __name__ == "__main__":
    write("01_quickstart.ipynb", QUICKSTART)
    write("02_sweeps_and_sensitivity.ipynb", SWEEPS)
    from make_notebook_03_calibration import CALIBRATION
    from make_notebook_04_discovery import DISCOVERY
    from make_notebook_05_steering import STEERING

    write("03_calibration.ipynb", CALIBRATION)
    write("04_discovery.ipynb", DISCOVERY)

    write("05_steering.ipynb", STEERING)
