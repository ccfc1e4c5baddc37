"""Write notebooks/05_steering.ipynb (no stored outputs) from the cell sources below.

    python scripts/make_notebook_05_steering.py

The notebook reads RUDDERJAX_NOTEBOOK_SMALL=1 (set by the test suite) to run at a small size.
"""

from make_notebooks import write

STEERING = [
    (
        "md",
        """# The steering engine (sec. 5.3): the rudder equation (5.7) with the model's own torque

delta'' = (Q_SG - F_Q)/I_ZZ,rudder (5.7) with I = m_rudder r_stock^2 (5.11), a steering gear whose available
torque is Q_SG,max cos delta (piston, 5.8), Q_SG,max (rotary vane, 5.9) or Q_SG,max cos^2 delta (ram, 5.4),
a maximum rudder rate, failures at a (traced) time t_fail, and F_Q from `rudderjax.evaluate`. Full-scale KCS,
ukc 100 %. Conventions: delta > 0 trailing edge to port; F_Q > 0 acts to reduce delta (README). See
`docs/steering.md` for the gear model and where every default comes from.""",
    ),
    (
        "code",
        """import os
import math
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
import equinox as eqx
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import rudderjax as rj
from rudderjax import steering as st

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"
DT = 0.02 if SMALL else 0.01          # s; RK4 in lax.scan (docs/steering.md: error vs dt)
DEG = math.pi / 180
ship = rj.load_ship("kcs-full")
c = ship.coefficients[1.0]
u_app, n_app = float(ship.u_ref), float(ship.n_ref)          # approach: 9 knots at 43 rpm
u_full, n_full = st.full_speed_condition(ship)               # 24 knots, n = u(1 - w_T)/(J D_P), J = 0.7
gear = st.SteeringGear("piston")                              # Q_SG,max = 1000 kNm, 65 deg in 28 s
print(f"I_ZZ = {float(gear.inertia):,.1f} kg m^2, max rate = {math.degrees(float(gear.max_rate)):.3f} deg/s")
print(f"approach u = {u_app} m/s, n = {n_app} 1/s;  full speed u = {u_full} m/s, n = {n_full:.4f} 1/s")""",
    ),
    (
        "md",
        """## Where can a free-running rudder rest? The zeros of F_Q(delta)

A zero is stable when dF_Q/d delta > 0 (a larger angle is pushed back). With the default (MMG-derived,
illustrative) coefficients the centre of pressure lies ahead of the stock at small angles (c_P(eps*) < 0),
so delta = 0 is an *unstable* zero and the stable ones lie near hard over.""",
    ),
    (
        "code",
        """for name, (u, n) in {"approach": (u_app, n_app), "full speed": (u_full, n_full)}.items():
    zeros = st.torque_free_angles(ship, c, u=u, n=n, delta_min_deg=-60, delta_max_deg=60)
    print(name, ", ".join(f"{z['delta_deg']:+.2f} deg ({'stable' if z['stable'] else 'unstable'})" for z in zeros))
d = np.linspace(-45, 45, 451 if SMALL else 1801)
fig, ax = plt.subplots(figsize=(7, 4))
for name, (u, n) in {"approach, 9 kn": (u_app, n_app), "full speed, 24 kn": (u_full, n_full)}.items():
    ax.plot(d, np.asarray(rj.evaluate(ship, c, u, 0.0, 0.0, n, jnp.deg2rad(d)).F_Q) / 1e3, label=name)
ax.axhline(0, color="k", lw=0.8)
ax.set(xlabel="delta [deg]", ylabel="F_Q [kNm]", title="KCS rudder torque, beta = gamma = 0")
ax.grid(alpha=0.3); ax.legend()
fig.savefig("steering_torque.png", dpi=100)""",
    ),
    (
        "md",
        """## Fig. 19a: rudder order +-10 deg at the approach condition, for several Q_SG,max

The ship motion is prescribed (straight ahead), so the order alternates every 25 s instead of switching
on heading. The runs are one `jax.vmap` over the maximum torque.""",
    ),
    (
        "code",
        """motion = st.ShipMotion.constant(u=u_app, n=n_app)
order = st.zigzag_order(10.0, half_period=25.0, n_orders=3 if SMALL else 5)
duration = float(order.t[-1]) + 25.0
torques = jnp.array([1000e3, 160e3, 100e3])
runs = jax.vmap(lambda Q: st.simulate(ship, c, eqx.tree_at(lambda g: g.Q_max, gear, Q), motion, order,
                                       dt=DT, n_steps=int(duration / DT), save_every=5))(torques)
fig, ax = plt.subplots(figsize=(8, 4))
ax.plot(runs.t[0], np.rad2deg(runs.delta_order[0]), "k--", lw=1, label="ordered")
for i, Q in enumerate(np.asarray(torques)):
    ax.plot(runs.t[i], np.rad2deg(runs.delta[i]), label=f"Q_SG,max = {Q / 1e3:.0f} kNm")
    print(f"{Q / 1e3:5.0f} kNm: delta in [{np.rad2deg(float(runs.delta[i].min())):+.2f}, "
          f"{np.rad2deg(float(runs.delta[i].max())):+.2f}] deg, end {np.rad2deg(float(runs.delta[i, -1])):+.2f} deg")
ax.set(xlabel="t [s]", ylabel="delta [deg]", title="rudder order +-10 deg, 9 kn, 43 rpm (piston gear)")
ax.grid(alpha=0.3); ax.legend()
fig.savefig("steering_zigzag.png", dpi=100)""",
    ),
    (
        "md",
        """## Fig. 19b: oil pressure lost, the free-running rudder (5.10)

Held at a start angle, pressure lost at t = 2 s; a `vmap` over the start angles. Each run ends at a stable
zero of the model's own F_Q(delta).""",
    ),
    (
        "code",
        """starts = jnp.deg2rad(jnp.array([-10.0, 10.0, -38.0, 30.0]))
free = jax.vmap(lambda d0: st.simulate(
    ship, c, gear, motion, st.RudderOrder(jnp.zeros(2), jnp.stack([d0, d0]), jnp.asarray(0.05)), st.oil_loss(2.0),
    delta0=d0, dt=DT, n_steps=int((40 if SMALL else 80) / DT), save_every=5))(starts)
stable = [z["delta_deg"] for z in st.torque_free_angles(ship, c, u=u_app, n=n_app) if z["stable"]]
fig, ax = plt.subplots(figsize=(8, 4))
for i in range(starts.size):
    end = np.rad2deg(float(free.delta[i, -1]))
    nearest = min(stable, key=lambda z: abs(z - end))
    print(f"start {np.rad2deg(float(starts[i])):+6.1f} deg -> {end:+.4f} deg; stable zero of F_Q: {nearest:+.4f} deg")
    assert abs(end - nearest) < 0.01
    ax.plot(free.t[i], np.rad2deg(free.delta[i]), label=f"start {np.rad2deg(float(starts[i])):+.0f} deg")
ax.set(xlabel="t [s]", ylabel="delta [deg]", title="oil pressure lost at t = 2 s, 9 kn, 43 rpm")
ax.grid(alpha=0.3); ax.legend()
fig.savefig("steering_oil_loss.png", dpi=100)""",
    ),
    ("md", "## Failures at a traced time: half pistons and a frozen rudder, vmapped over kinds and t_fail"),
    (
        "code",
        """order35 = st.step_order(35.0, initial_deg=-35.0)
big = eqx.tree_at(lambda g: g.Q_max, gear, jnp.asarray(5e6))
cases = [(kind, tf) for kind in ("half-pistons", "frozen") for tf in (5.0, 10.0, 15.0)]
# a Failure is a pytree of arrays: stack several and vmap over them (kinds and times in one batch)
fails = jax.tree.map(lambda *x: jnp.stack(x), *[st.failure(kind, tf) for kind, tf in cases])
r = jax.vmap(lambda f: st.simulate(ship, c, big, motion, order35, f, delta0=-35 * DEG, dt=DT,
                                    n_steps=int(30 / DT), save_every=5))(fails)
fig, ax = plt.subplots(figsize=(8, 4))
for i, (kind, tf) in enumerate(cases):
    print(f"{kind:12s} at {tf:4.1f} s: delta(30 s) = {np.rad2deg(float(r.delta[i, -1])):+8.3f} deg")
    ax.plot(r.t[i], np.rad2deg(r.delta[i]), "-" if kind == "frozen" else "--", label=f"{kind}, t_fail = {tf:.0f} s")
ax.set(xlabel="t [s]", ylabel="delta [deg]", title="failures during a -35 -> +35 deg order, 9 kn")
ax.grid(alpha=0.3); ax.legend(fontsize=8)
fig.savefig("steering_failures.png", dpi=100)
# the end angle is differentiable with respect to the failure time: d delta / d t_fail = max rate / 2
g = jax.grad(lambda tf: st.simulate(ship, c, big, motion, order35, st.half_pistons(tf), delta0=-35 * DEG,
                                    dt=DT, n_steps=int(20 / DT)).delta[-1])(jnp.asarray(8.0))
half_rate = math.degrees(float(gear.max_rate)) / 2
print(f"d delta(20 s)/d t_fail = {math.degrees(float(g)):.4f} deg/s (half the max rate: {half_rate:.4f} deg/s)")""",
    ),
    (
        "md",
        """## The IMO check: 35 deg -> 30 deg on the other side in <= 28 s at full speed

At full speed the water's torque on the way back through the small angles peaks above 1000 kNm with the
default coefficients, so 1000 kNm does not pass. The rate of 65 deg in 28 s cannot pass with any torque
(28 s plus the servo lag), so the check uses a gear of 2.5 deg/s. The least passing torque per gear type:
a batched bisection and a Newton polish on the differentiable crossing time.""",
    ),
    (
        "code",
        """gears = ("rotary-vane",) if SMALL else ("piston", "rotary-vane", "ram")
kw = dict(u=u_full, n=n_full, dt=DT, sides=(1.0,) if SMALL else (1.0, -1.0))   # the sides are mirror images
fig, ax = plt.subplots(figsize=(8, 4))
for name in gears:
    g = st.default_gear(name, max_rate=2.5 * DEG)
    res = st.imo_check(ship, c, g, **kw)
    print(f"{name:12s} 1000 kNm: t(35->30) = {float(res.time_35_to_30.max()):.2f} s, passes {bool(res.passes.all())}, "
          f"end {np.rad2deg(float(res.final_delta[0])):+.2f} deg")
    ax.plot(res.t[0], np.rad2deg(res.delta[0]), label=f"{name}, 1000 kNm")
    if SMALL:  # the search compiles three programs: the test suite runs it in tests/test_steering.py
        Q_try = 1.5e6
    else:
        m = st.min_passing_torque(ship, c, g, **kw)
        Q_try = m.Q_min
        print(f"{'':12s} least passing Q_SG,max = {m.Q_min / 1e3:.1f} kNm (dt/dQ = {m.dtime_dQ * 1e3:.4f} s/kNm)")
    at = st.imo_check(ship, c, eqx.tree_at(lambda x: x.Q_max, g, jnp.asarray(Q_try)), **kw)
    t_try = float(at.time_35_to_30.max())
    print(f"{'':12s} {Q_try / 1e3:.1f} kNm: t(35->30) = {t_try:.4f} s, passes {bool(at.passes.all())}")
    ax.plot(at.t[0], np.rad2deg(at.delta[0]), "--", label=f"{name}, {Q_try / 1e3:.0f} kNm")
ax.axhline(-30, color="k", lw=0.8, ls=":"); ax.axvline(28, color="k", lw=0.8, ls=":")
ax.set(xlabel="t [s]", ylabel="delta [deg]", title="IMO check, 24 kn")
ax.grid(alpha=0.3); ax.legend(fontsize=8)
fig.savefig("steering_imo.png", dpi=100)""",
    ),
]


if __name__ == "__main__":
    write("05_steering.ipynb", STEERING)
