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
# # Manoeuvres end to end: the four-quadrant rudder inside a 3-DOF MMG ship
#
# `rudderjax.manoeuvring` puts this package's rudder into the MMG standard method of Yasukawa &
# Yoshimura (2015): hull forces from the published derivatives, the propeller's four-quadrant thrust
# (4.1) with the MMG wake w_P(beta_P), and the rudder's F_X, F_Y turned into hull forces with the
# interaction coefficients (1 - t_R), (1 + a_H), x_R + a_H x_H. The MMG standard rudder is a selectable
# reference. The KVLCC2 runs below start from a steady approach at 15.5 knots (Fn 0.142) with the
# propeller rate solved for it; the KCS run is the paper's Fig. 19a as a coupled run, with the steering
# gear of `rudderjax.steering` driven by the rudder's own torque F_Q. Conventions: this package's rudder
# sign, delta > 0 trailing edge to port (a starboard rudder is negative); heading clockwise.
# `docs/guides/manoeuvring.md` has the equations, the coefficient tables and the comparison with the
# MARIN free-running tests; `rudderjax manoeuvre` runs the same from the command line.

# %%
# %matplotlib inline
import math
import os

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import rudderjax.manoeuvring as mv
from rudderjax.app import manoeuvre_cases as cases
from rudderjax.steering import ship_gear

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"  # the 7 m model and shorter runs (the test suite sets it)
ship = mv.load_manoeuvring_ship("kvlcc2-model" if SMALL else "kvlcc2")
L, B = float(ship.ship.L_pp), float(ship.ship.B)
n = float(mv.approach_rate(ship))
print(
    f"{ship.name}: L_pp {L:g} m, approach {float(ship.U0):.3f} m/s at n = {n:.4f} 1/s ({60 * n:.1f} rpm), "
    f"rudder rate {math.degrees(float(ship.max_rate)):.2f} deg/s, time step {mv.default_dt(ship):.4f} s"
)

# %% [markdown]
# ## 10/10 and 20/20 zigzags, first to starboard: the four-quadrant and the MMG rudder
#
# The zigzag reverses the rudder each time the heading change reaches the check angle; the reversal
# times are part of the integration state (interpolated inside the step), so the run is differentiable
# in every coefficient. The MMG rudder is the reference the KVLCC2's four-quadrant coefficients were
# derived from, so the two agree to a few tenths of a degree.

# %%
runs = []
for angle in (10.0, 20.0):
    four = mv.zigzag(ship, angle, n=n)
    mmg = mv.zigzag(
        ship,
        angle,
        n=float(mv.approach_rate(ship, rudder=ship.mmg_rudder, propeller=ship.mmg_thrust)),
        rudder=ship.mmg_rudder,
        propeller=ship.mmg_thrust,
    )
    print(
        f"{angle:g}/{angle:g}: overshoots {np.round(four.metrics['overshoot_deg'][:2], 2)} deg (MMG rudder "
        f"{np.round(mmg.metrics['overshoot_deg'][:2], 2)}), time to the second execute "
        f"{four.metrics['time_to_second_execute_s']:.1f} s"
    )
    runs += [(f"{angle:g}/{angle:g} four-quadrant", four.trajectory), (f"{angle:g}/{angle:g} MMG", mmg.trajectory)]
cases.plot_time_histories(runs, title=f"{ship.name}: zigzags, first to starboard")

# %% [markdown]
# ## The 35 deg turning circle
#
# Advance (at 90 deg heading change) and tactical diameter (at 180 deg), from the execute position. The
# MARIN free-running test of SIMMAN 2008 gave 3.15 and 3.35 L_pp to starboard (3.02 and 3.07 L_pp to
# port); the guide has the whole comparison and how sure the numbers are.

# %%
turn = mv.turning_circle(ship, 35.0, n=n)
m = turn.metrics
print(
    f"advance {m['advance_m'] / L:.2f} L, transfer {m['transfer_m'] / L:.2f} L, tactical diameter "
    f"{m['tactical_diameter_m'] / L:.2f} L; steady U/U0 {m['steady_speed_ratio']:.2f}, drift {m['steady_drift_deg']:.1f} deg; "
    f"90 deg at {m['time_to_90_s']:.0f} s, 180 deg at {m['time_to_180_s']:.0f} s"
)
cases.plot_turning(turn.trajectory, m, L_pp=L, B=B, title=f"{ship.name}: 35 deg turning circle to starboard")

# %% [markdown]
# ## Crash stop: full ahead to full astern
#
# The propeller rate is reversed from n to -n over 0.5 L_pp/U0; the ship passes through quadrant 2 of the
# propeller and of the rudder (u > 0, n < 0), which the four-quadrant model covers and the MMG
# polynomials do not.

# %%
stop = mv.crash_stop(ship, n=n)
s = stop.metrics
print(
    f"time to stop {s['time_to_stop_s']:.0f} s, track reach {s['track_reach_m']:.0f} m ({s['track_reach_m'] / L:.1f} L), "
    f"lateral deviation {s['lateral_deviation_m']:.2g} m"
)
cases.plot_time_histories([("crash stop", stop.trajectory)], title=f"{ship.name}: crash stop")

# %% [markdown]
# ## Fig. 19a as a coupled run: the KCS with a 1000, a 100 and a 30 kNm steering gear
#
# 10/2.5 zigzag at 9 knots and 43 rpm. The rudder angle now comes from the steering gear's rudder
# equation (5.7), loaded by the rudder's own F_Q at the ship's instantaneous motion; the gear is the
# ship's (`ship_gear`: piston, 65 deg in 28 s, hydraulic lock, stops). The water's torque in this zigzag
# stays below about 72 kNm, so the paper's 100 kNm gear is hardly ever torque-limited and the run barely
# changes; a 30 kNm gear cannot hold the rudder against the water: the rudder lags the order, the
# zigzag loses its reversals and the track changes.

# %%
kcs = mv.load_manoeuvring_ship("kcs-full")
fig19 = {}
for torque in (1000.0, 100.0, 30.0):
    gear = ship_gear(kcs.ship, Q_max=torque * 1e3)
    fig19[torque] = mv.zigzag(kcs, 10.0, 2.5, n=0.71667, steering="gear", gear=gear, duration=300.0 if SMALL else 600.0)
    tr = fig19[torque].trajectory
    lag = np.degrees(np.mean(np.abs(tr.delta - tr.delta_order)))
    print(
        f"{torque:g} kNm: overshoots {np.round(fig19[torque].metrics['overshoot_deg'][:3], 2)} deg, largest |F_Q| "
        f"{np.max(np.abs(tr.F_Q)) / 1e3:.0f} kNm, mean lag of the rudder {lag:.2f} deg"
    )
cases.plot_time_histories(
    [(f"{q:g} kNm", r.trajectory) for q, r in fig19.items()], title="KCS 10/2.5 zigzag with the steering gear in the loop"
)

# %%
cases.plot_track(
    [(f"{q:g} kNm", r.trajectory) for q, r in fig19.items()],
    L_pp=float(kcs.ship.L_pp),
    B=float(kcs.ship.B),
    title="KCS 10/2.5 zigzag: tracks",
)
