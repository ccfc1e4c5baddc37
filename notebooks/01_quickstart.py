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
# # rudderjax quick start
#
# The four-quadrant rudder force and torque model of Delefortrie et al. for the KCS model of the
# towing tank (scale 1:52.667, `rudderjax.load_ship("kcs")`): a few operating points, the
# four-quadrant force map and a gradient.
#
# Conventions (see `docs/model.md`): x forward, y starboard, z down; u > 0 ahead, n > 0 propeller
# ahead; delta > 0 trailing edge to port; F_Q > 0 acts to reduce delta. Inputs in SI units with the
# rudder angle in degrees at the edges (`rudder_forces`, `force_map`), radians inside (`evaluate`).
#
# The quadrants are those of the towing tank: Q1 ship ahead and propeller ahead, Q2 ahead / astern,
# Q3 astern / astern, Q4 astern / ahead. The apparent loading angle eps* of eq. (4.3) runs over all
# four of them: 0 deg is bollard pull ahead, 90 deg ahead with the propeller stopped, +-180 deg
# bollard pull astern.

# %%
# %matplotlib inline
import os

import jax

jax.config.update("jax_enable_x64", True)  # before any array is made: the model is checked in float64

import jax.numpy as jnp
import numpy as np

import rudderjax as rj
from rudderjax.app import plots

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"  # a smaller map (the test suite sets it)
ship = rj.load_ship("kcs")
print(f"{ship.name}: L_pp = {float(ship.L_pp)} m, D_P = {float(ship.propeller.D_P)} m, C_T curve: {ship.propeller.C_T.name}")

# %% [markdown]
# ## A few operating points, one in each quadrant (delta = 15 deg, beta = gamma = 0)
#
# `rj.rudder_forces` takes the ship's velocities (u, v [m/s], r [rad/s]), the propeller rate n [1/s] and
# the rudder angle [deg]; every argument broadcasts. It returns the forces and the inflow that made them.

# %%
points = {
    "Q1 ahead, propeller ahead": (0.64, 5.2),
    "Q2 ahead, propeller astern": (0.64, -5.2),
    "Q3 astern, propeller astern": (-0.3, -5.2),
    "Q4 astern, propeller ahead": (-0.3, 5.2),
    "bollard pull ahead": (0.0, 5.2),
}
print(f"{'':30s} {'u_R [m/s]':>10s} {'F_X [N]':>9s} {'F_Y [N]':>9s} {'F_Q [N mm]':>11s} {'eps* [deg]':>11s}")
for name, (u, n) in points.items():
    f = rj.rudder_forces(ship, u=u, v=0.0, r=0.0, n=n, delta=15.0)
    print(
        f"{name:30s} {float(f.u_R):+10.3f} {float(f.F_X):+9.3f} {float(f.F_Y):+9.3f} "
        f"{1000 * float(f.F_Q):+11.2f} {np.rad2deg(float(f.eps_star)):+11.1f}"
    )

# %% [markdown]
# ## The four-quadrant force map over delta x eps*
#
# `rj.force_map` evaluates the model on the product of its axes (degrees) at the ship's reference speed
# V_ref and returns an xarray Dataset with dims (ukc, delta, eps_star, beta, gamma). The dashed lines are
# the quadrant boundaries; the black line is the zero contour.

# %%
step = 10.0 if SMALL else 2.0  # eps* step [deg]; delta every step / 2
ds = rj.force_map(ship, delta=np.arange(-35, 35.1, step / 2), eps_star=np.arange(-180, 180.1, step), progress=False)
print(ds.F_Y.sel(ukc=1.0, beta=0.0, gamma=0.0, delta=10.0).to_series().iloc[:: max(1, ds.eps_star.size // 8)])

# %%
plots.plot_sweep(ds)[1.0]

# %% [markdown]
# ## A gradient: the sensitivity of F_Y to the jet contraction and to the rudder angle
#
# `rj.evaluate` is the pure model (angles in radians): `jax.grad` reaches every coefficient table and
# every input. Here dF_Y/dK_m, dF_Y/d eta and dF_Y/d delta at the Q1 point, checked against a central
# difference.

# %%
c = ship.coefficients[1.0]


def F_Y(c, delta_rad):
    return rj.evaluate(ship, c, 0.64, 0.0, 0.0, 5.2, delta_rad).F_Y


g_coeff, g_delta = jax.grad(F_Y, argnums=(0, 1))(c, jnp.deg2rad(15.3))
print("dF_Y/dK_m (lateral set)  =", float(g_coeff.lateral.K_m.values[0]), "N")
print("dF_Y/d eta (lateral set) =", float(g_coeff.lateral.eta), "N")
print("dF_Y/d delta             =", float(g_delta), "N/rad")
# 15.3 deg lies between two knots of the 1-deg open-water table, where the model is smooth
h = 1e-6
fd = (F_Y(c, jnp.deg2rad(15.3) + h) - F_Y(c, jnp.deg2rad(15.3) - h)) / (2 * h)
print("central difference       =", float(fd), "N/rad")
assert abs(float(fd) - float(g_delta)) < 1e-6 * abs(float(fd))
