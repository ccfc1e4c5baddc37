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


def write(name, cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell(s) if k == "md" else nbformat.v4.new_code_cell(s) for k, s in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    ROOT.mkdir(exist_ok=True)
    nbformat.write(nb, ROOT / name)


if __name__ == "__main__":
    write("01_quickstart.ipynb", QUICKSTART)
    from make_notebook_05_steering import STEERING

    write("05_steering.ipynb", STEERING)
