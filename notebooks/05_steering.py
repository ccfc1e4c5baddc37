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
# The ship's motion is prescribed here (no manoeuvring model): the rudder sees a constant u and n.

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
gear = st.default_gear("piston")  # Q_SG,max = 1000 kNm, 65 deg in 28 s
print(f"I_ZZ = {float(gear.inertia):,.1f} kg m^2, max rate = {math.degrees(float(gear.max_rate)):.3f} deg/s")
print(f"approach u = {u_app} m/s, n = {n_app} 1/s;  full speed u = {u_full} m/s, n = {n_full:.4f} 1/s")

# %% [markdown]
# ## Where can a free-running rudder rest? The zeros of F_Q(delta)
#
# A zero is stable when dF_Q/d delta > 0 (a larger angle is pushed back). With the default (MMG-derived,
# illustrative) coefficients the centre of pressure lies ahead of the stock at small angles
# (c_P(eps*) < 0), so delta = 0 is an *unstable* zero and the stable ones lie near hard over.

# %%
conditions = {"approach, 9 kn": (u_app, n_app), "full speed, 24 kn": (u_full, n_full)}
d = np.linspace(-45, 45, 451 if SMALL else 1801)
fig, ax = plots.new_figure(figsize=(7, 4), constrained_layout=True)
for name, (u, n) in conditions.items():
    zeros = st.torque_free_angles(ship, c, u=u, n=n, delta_min_deg=-60, delta_max_deg=60)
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
# switching on heading. The runs are one `jax.vmap` over the maximum torque.

# %%
motion = st.ShipMotion.constant(u=u_app, n=n_app)
order = st.zigzag_order(10.0, half_period=25.0, n_orders=3 if SMALL else 5)
duration = float(order.t[-1]) + 25.0
torques = jnp.array([1000e3, 160e3, 100e3])
runs = jax.vmap(
    lambda Q: st.simulate(
        ship, c, eqx.tree_at(lambda g: g.Q_max, gear, Q), motion, order, dt=DT, n_steps=int(duration / DT), save_every=5
    )
)(torques)
each = [jax.tree.map(lambda x, i=i: x[i], runs) for i in range(torques.size)]
for Q, run in zip(np.asarray(torques), each):
    print(
        f"{Q / 1e3:5.0f} kNm: delta in [{np.rad2deg(float(run.delta.min())):+.2f}, "
        f"{np.rad2deg(float(run.delta.max())):+.2f}] deg, end {np.rad2deg(float(run.delta[-1])):+.2f} deg"
    )
steering_cases.plot_zigzag(each, np.asarray(torques), title="rudder order +-10 deg, 9 kn, 43 rpm (piston gear)")

# %% [markdown]
# ## Fig. 19b: oil pressure lost, the free-running rudder (5.10)
#
# Held at a start angle, pressure lost at t = 2 s; a `vmap` over the start angles. Each run ends at a
# stable zero of the model's own F_Q(delta) (dotted lines).

# %%
starts = jnp.deg2rad(jnp.array([-10.0, 10.0, -38.0, 30.0]))


def free_run(d0):
    """Hold the rudder at d0 [rad]; the oil pressure is lost at t = 2 s."""
    hold = st.RudderOrder(jnp.zeros(2), jnp.stack([d0, d0]), jnp.asarray(0.05))
    n_steps = int((40 if SMALL else 80) / DT)
    return st.simulate(ship, c, gear, motion, hold, st.oil_loss(2.0), delta0=d0, dt=DT, n_steps=n_steps, save_every=5)


free = jax.vmap(free_run)(starts)
stable = [z["delta_deg"] for z in st.torque_free_angles(ship, c, u=u_app, n=n_app) if z["stable"]]
fig, ax = plots.new_figure(figsize=(8, 4), constrained_layout=True)
for i in range(starts.size):
    end = np.rad2deg(float(free.delta[i, -1]))
    nearest = min(stable, key=lambda z: abs(z - end))
    print(f"start {np.rad2deg(float(starts[i])):+6.1f} deg -> {end:+.4f} deg; stable zero of F_Q: {nearest:+.4f} deg")
    assert abs(end - nearest) < 0.01
    ax.plot(free.t[i], np.rad2deg(free.delta[i]), label=f"start {np.rad2deg(float(starts[i])):+.0f} deg")
for z in stable:
    if abs(z) <= 60:
        ax.axhline(z, color="k", lw=0.8, ls=":")
ax.set(xlabel="t [s]", ylabel="delta [deg]", title="oil pressure lost at t = 2 s, 9 kn, 43 rpm")
ax.grid(alpha=0.3)
ax.legend()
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
# At full speed the water's torque on the way back through the small angles peaks above 1000 kNm with
# the default coefficients, so 1000 kNm does not pass. The rate of 65 deg in 28 s cannot pass with any
# torque (28 s plus the servo lag), so the check uses a gear of 2.5 deg/s. The least passing torque per
# gear type: a batched bisection and a Newton polish on the differentiable crossing time.

# %%
gears = ("rotary-vane",) if SMALL else ("piston", "rotary-vane", "ram")
kw = dict(u=u_full, n=n_full, dt=DT, sides=(1.0,) if SMALL else (1.0, -1.0))  # the sides are mirror images
traces = []
for name in gears:
    g = st.default_gear(name, max_rate=2.5 * DEG)
    res = st.imo_check(ship, c, g, **kw)
    m = st.min_passing_torque(ship, c, g, **kw)
    at_min = st.imo_check(ship, c, eqx.tree_at(lambda x: x.Q_max, g, jnp.asarray(m.Q_min)), **kw)
    print(
        f"{name:12s} 1000 kNm: t(35->30) = {float(res.time_35_to_30.max()):.2f} s, passes {bool(res.passes.all())}; "
        f"least passing Q_SG,max = {m.Q_min / 1e3:.1f} kNm (t = {float(at_min.time_35_to_30.max()):.4f} s, "
        f"dt/dQ = {m.dtime_dQ * 1e3:.4f} s/kNm, {m.binding} binding)"
    )
    traces.append((name, res, at_min))
steering_cases.plot_imo(traces, Q_max=1.0e6, title="IMO check, 24 kn")
