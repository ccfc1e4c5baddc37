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
# # The steering engine (sec. 5.3): the rudder equation (5.7) with the model's own torque
#
# delta'' = (Q_SG - F_Q) / I_ZZ,rudder (5.7) with I = m_rudder r_stock^2 (5.11), a steering gear whose
# available torque is Q_SG,max cos delta (piston, 5.8), Q_SG,max (rotary vane, 5.9) or
# Q_SG,max cos^2 delta (ram, 5.4), a maximum rudder rate, failures at a (traced) time t_fail, and F_Q
# from `rj.evaluate`. Full-scale KCS (`rj.load_ship("kcs-full")`), ukc 100 %. Conventions: delta > 0
# trailing edge to port; F_Q > 0 acts to reduce delta. See `docs/guides/steering.md` for the gear model
# and where every default comes from; `rudderjax steer` runs the same cases from the command line.
#
# The gear is a rate servo with a torque limit and a **hydraulic lock**: while it works, the water can
# neither drive the rudder faster than the maximum rate nor push it back; what the torque limit caps is
# how hard the gear can push. The rudder stops are at +-37 deg (inelastic). The gear comes from the
# ship file's `[steering]` section (`st.ship_gear`). The ship's motion is prescribed here (no
# manoeuvring model): the rudder sees a constant u and n.

# %%
# %matplotlib inline
import math
import os

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import rudderjax as rj
from rudderjax import steering as st
from rudderjax.app import plots, steering_cases

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"  # shorter, coarser runs (the test suite sets it)
DT = 0.02 if SMALL else 0.01  # time step [s]; RK4 in lax.scan (docs/guides/steering.md: error against dt)
DEG = math.pi / 180
ship = rj.load_ship("kcs-full")
c = ship.coefficients[1.0]
u_app, n_app = float(ship.u_ref), float(ship.n_ref)  # approach: 9 knots at 43 rpm
u_full, n_full = st.full_speed_condition(ship)  # 24 knots, n = u (1 - w_T) / (J D_P), J = 0.7
gear = st.ship_gear(ship)  # the [steering] section of kcs-full.toml: piston, 1000 kNm, 65 deg in 28 s
print(st.gear_source(ship))
print(
    f"I_ZZ = {float(gear.inertia):,.1f} kg m^2, max rate = {math.degrees(float(gear.max_rate)):.3f} deg/s, "
    f"stops +-{math.degrees(float(gear.stop)):.0f} deg, damping {gear.damping_model}"
)
print(f"approach u = {u_app} m/s, n = {n_app} 1/s;  full speed u = {u_full} m/s, n = {n_full:.4f} 1/s")

# %% [markdown]
# ## Where can a free-running rudder rest? The zeros of F_Q(delta)
#
# A zero is stable when dF_Q/d delta > 0 (a larger angle is pushed back). The default torque coefficients
# are calibrated to the paper's Fig. 19b (`docs/data.md`): the rudder is stable at small angles ahead
# (the centre of pressure aft of the stock) and the single-screw propeller's asymmetry puts the torque-free
# angle at +7.5 deg, not at 0: the only zero within the stops, at the approach condition and at full speed.

# %%
conditions = {"approach, 9 kn": (u_app, n_app), "full speed, 24 kn": (u_full, n_full)}
d = np.linspace(-45, 45, 451 if SMALL else 1801)
fig, ax = plots.new_figure(figsize=(7, 4), constrained_layout=True)
for name, (u, n) in conditions.items():
    zeros = st.torque_free_angles(ship, c, u=u, n=n, delta_min_deg=-37, delta_max_deg=37)
    print(name, ", ".join(f"{z['delta_deg']:+.2f} deg ({'stable' if z['stable'] else 'unstable'})" for z in zeros))
    ax.plot(d, np.asarray(rj.evaluate(ship, c, u, 0.0, 0.0, n, jnp.deg2rad(d)).F_Q) / 1e3, label=name)
ax.axhline(0, color="k", lw=0.8)
ax.set(xlabel="delta [deg]", ylabel="F_Q [kNm]", title="KCS rudder torque, beta = gamma = 0")
ax.grid(alpha=0.3)
ax.legend()
fig

# %% [markdown]
# ## Fig. 19a: rudder order +-10 deg at the approach condition, for several Q_SG,max
#
# The ship motion is prescribed (straight ahead), so the order alternates every 25 s instead of
# switching on heading. The runs are one `jax.vmap` over the maximum torque: with 1000 kNm the rudder
# moves at the rate limit; with 100 kNm it is slower towards -10 deg, where the water's torque (plus
# the damping at that rate) comes close to the gear's; with 10 kNm it cannot push far from +7.5 deg.
# In every case the measured rate stays within the limit.

# %%
motion = st.ShipMotion.constant(u=u_app, n=n_app)
order = st.zigzag_order(10.0, half_period=25.0, n_orders=3 if SMALL else 5)
duration = float(order.t[-1]) + 25.0
torques = jnp.array([1000e3, 100e3, 10e3])
runs = jax.vmap(
    lambda Q: st.simulate(
        ship, c, eqx.tree_at(lambda g: g.Q_max, gear, Q), motion, order, dt=DT, n_steps=int(duration / DT), save_every=5
    )
)(torques)
each = [jax.tree.map(lambda x, i=i: x[i], runs) for i in range(torques.size)]
for Q, run in zip(np.asarray(torques), each):
    top = np.rad2deg(float(jnp.max(jnp.abs(run.rate))))
    print(
        f"{Q / 1e3:5.0f} kNm: delta in [{np.rad2deg(float(run.delta.min())):+.2f}, "
        f"{np.rad2deg(float(run.delta.max())):+.2f}] deg, largest rate {top:.4f} deg/s"
    )
    assert top <= math.degrees(float(gear.max_rate)) * (1 + 1e-9)
steering_cases.plot_zigzag(each, np.asarray(torques), title="rudder order +-10 deg, 9 kn, 43 rpm (piston gear)")

# %% [markdown]
# ## Fig. 19b: oil pressure lost, the free-running rudder (5.10)
#
# Held at a start angle, pressure lost at t = 2 s; a `vmap` over the start angles and two damping settings.
# With the default damping (the thin-aerofoil pitch damping, not in the paper) each run creeps to the
# stable zero of the model's own F_Q(delta), +7.5 deg (dotted; heavily overdamped there, so it takes a
# minute). With the paper's setting ((5.10) exactly, no damping) the rudder swings for ever about an
# average angle: the paper's "towards an average angle of +7.5 deg".

# %%
starts = jnp.deg2rad(jnp.array([-10.0, 10.0, -30.0, 30.0]))
paper_gear = st.ship_gear(ship, damping_model="paper")
stable = [
    z["delta_deg"] for z in st.torque_free_angles(ship, c, u=u_app, n=n_app, delta_min_deg=-37, delta_max_deg=37) if z["stable"]
]


def free_run(d0, g):
    """Hold the rudder at d0 [rad] with gear g; the oil pressure is lost at t = 2 s."""
    hold = st.RudderOrder(jnp.zeros(2), jnp.stack([d0, d0]), jnp.asarray(0.05))
    n_steps = int((60 if SMALL else 100) / (2 * DT))
    return st.simulate(ship, c, g, motion, hold, st.oil_loss(2.0), delta0=d0, dt=2 * DT, n_steps=n_steps, save_every=5)


gears2 = jax.tree.map(lambda a, b: jnp.stack([a, b]), gear, paper_gear)
free = jax.vmap(lambda g: jax.vmap(lambda d0: free_run(d0, g))(starts))(gears2)  # [damping setting, start]
fig, ax = plots.new_figure(1, 2, figsize=(11, 4), constrained_layout=True)
for i in range(starts.size):
    d_start = np.rad2deg(float(starts[i]))
    end = np.rad2deg(float(free.delta[0, i, -1]))
    swing = np.rad2deg(np.asarray(free.delta[1, i]))[np.asarray(free.t[1, i]) > 2.5]
    stop_hit = np.max(np.abs(swing)) > math.degrees(float(gear.stop)) - 1e-6  # an inelastic stop took energy
    mean = "hits a stop" if stop_hit else f"mean {swing.mean():+.2f} deg"
    print(
        f"start {d_start:+6.1f} deg -> damped {end:+.4f} deg (zero of F_Q {stable[0]:+.4f}); "
        f"paper: swings in [{swing.min():+.2f}, {swing.max():+.2f}] deg, {mean}"
    )
    assert abs(end - stable[0]) < (0.5 if SMALL else 0.01)
    ax[0].plot(free.t[0, i], np.rad2deg(free.delta[0, i]), label=f"start {d_start:+.0f} deg")
ax[1].plot(free.t[1, 0], np.rad2deg(free.delta[1, 0]), label="paper: no damping, start -10 deg")
for a in ax.flat:
    a.axhline(stable[0], color="k", lw=0.8, ls=":")
    a.set(xlabel="t [s]", ylabel="delta [deg]")
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
ax[0].set(title="oil pressure lost at t = 2 s, 9 kn, 43 rpm (damped)")
ax[1].set(title="the same, damping 'paper' ((5.10) exactly)")
fig

# %% [markdown]
# ## Failures at a traced time: half pistons and a frozen rudder, vmapped over kinds and t_fail
#
# A `Failure` is a pytree of arrays: several stack into one batch, kinds and times together.

# %%
order35 = st.step_order(35.0, initial_deg=-35.0)
big = eqx.tree_at(lambda g: g.Q_max, gear, jnp.asarray(5e6))
cases = [(kind, tf) for kind in ("half-pistons", "frozen") for tf in (5.0, 10.0, 15.0)]
fails = jax.tree.map(lambda *x: jnp.stack(x), *[st.failure(kind, tf) for kind, tf in cases])
r = jax.vmap(
    lambda f: st.simulate(ship, c, big, motion, order35, f, delta0=-35 * DEG, dt=DT, n_steps=int(30 / DT), save_every=5)
)(fails)
fig, ax = plots.new_figure(figsize=(8, 4), constrained_layout=True)
for i, (kind, tf) in enumerate(cases):
    print(f"{kind:12s} at {tf:4.1f} s: delta(30 s) = {np.rad2deg(float(r.delta[i, -1])):+8.3f} deg")
    style = dict(ls="-" if kind == "frozen" else "--", color=f"C{i % 3}")  # one colour per t_fail
    ax.plot(r.t[i], np.rad2deg(r.delta[i]), **style, label=f"{kind}, t_fail = {tf:.0f} s")
ax.set(xlabel="t [s]", ylabel="delta [deg]", title="failures during a -35 -> +35 deg order, 9 kn")
ax.grid(alpha=0.3)
ax.legend(fontsize=8)
fig

# %% [markdown]
# The end angle is differentiable with respect to the failure time: with half the pistons lost while the
# rudder moves at its maximum rate, d delta / d t_fail is half that rate.

# %%
ddelta_dtfail = jax.grad(
    lambda tf: st.simulate(
        ship, c, big, motion, order35, st.half_pistons(tf), delta0=-35 * DEG, dt=DT, n_steps=int(20 / DT)
    ).delta[-1]
)(jnp.asarray(8.0))
half_rate = math.degrees(float(gear.max_rate)) / 2
print(f"d delta(20 s)/d t_fail = {math.degrees(float(ddelta_dtfail)):.4f} deg/s (half the max rate: {half_rate:.4f} deg/s)")

# %% [markdown]
# ## The IMO check: 35 deg -> 30 deg on the other side in <= 28 s at full speed
#
# With the stable default rudder the water's torque grows towards hard over: at full speed it is
# 1644 kNm at -35 deg and 1222 kNm at +35 deg (the asymmetric single-screw rudder), so 1000 kNm does
# not pass and reaching 35 deg on the harder side decides the least passing torque ("reach"). The rate
# of 65 deg in 28 s cannot pass with any torque (28 s plus the servo lag), so the check uses a gear of
# 2.5 deg/s. The least passing torque per gear type: a batched bisection on pass/fail (and a Newton
# polish on the differentiable crossing time where the 28 s decide).

# %%
gears = ("rotary-vane",) if SMALL else ("piston", "rotary-vane", "ram")
kw = dict(u=u_full, n=n_full, dt=DT, sides=(1.0,) if SMALL else (1.0, -1.0))  # +35 -> -30 deg is the harder side
traces = []
for name in gears:
    g = st.ship_gear(ship, name, max_rate=2.5 * DEG)
    res = st.imo_check(ship, c, g, **kw)
    m = st.min_passing_torque(ship, c, g, rounds=2 if SMALL else 3, points=8 if SMALL else 12, **kw)
    at_min = st.imo_check(ship, c, eqx.tree_at(lambda x: x.Q_max, g, jnp.asarray(m.Q_min)), **kw)
    print(
        f"{name:12s} 1000 kNm: ends at {np.rad2deg(np.asarray(res.final_delta)).round(2)} deg, passes {bool(res.passes.all())}; "
        f"least passing Q_SG,max = {m.Q_min / 1e3:.1f} kNm (t = {float(at_min.time_35_to_30.max()):.4f} s, {m.binding} binding, "
        f"largest rate {np.rad2deg(float(jnp.max(jnp.abs(at_min.rate)))):.4f} deg/s)"
    )
    traces.append((name, res, at_min))
steering_cases.plot_imo(traces, Q_max=1.0e6, title="IMO check, 24 kn")
