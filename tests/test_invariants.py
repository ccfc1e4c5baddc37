"""Physical invariants: lift does no work, mirror symmetry, twin rudders, zero inflow."""

import equinox as eqx
import numpy as np
import pytest

import rudderjax as rj
from rudderjax.forces import flow_at_rudder, rudder_force


def test_lift_does_no_work(kcs, rng):
    """F . (u_R, v_R) = -1/2 rho A_R V_R^3 C_D(alpha), per force direction, at random points."""
    m = 300
    f = rj.rudder_forces(
        kcs,
        u=rng.uniform(-1.5, 1.5, m),
        v=rng.uniform(-0.4, 0.4, m),
        r=rng.uniform(-0.3, 0.3, m),
        n=rng.uniform(-12, 12, m),
        delta=rng.uniform(-180, 180, m),
    )
    ow = kcs.rudder.open_water
    rho, A_R = float(kcs.rho), float(kcs.rudder.A_R)
    for flow in (f.flow_x, f.flow_y):
        F_X, F_Y = rudder_force(flow, C_L=ow.C_L(flow.alpha), C_D=ow.C_D(flow.alpha), rho=rho, A_R=A_R)
        power = np.asarray(F_X * flow.u_R + F_Y * flow.v_R)
        want = -0.5 * rho * A_R * np.asarray(flow.V_R) ** 3 * np.asarray(ow.C_D(flow.alpha))
        np.testing.assert_allclose(power, want, rtol=1e-12, atol=1e-14)
        assert np.all(power <= 0)
    # the model's F_X comes from the longitudinal set and F_Y from the lateral one; with the default
    # (identical) sets the pair obeys the same identity
    power = np.asarray(f.F_X * f.u_R + f.F_Y * f.v_R)
    np.testing.assert_allclose(
        power, -0.5 * rho * A_R * np.asarray(f.flow_y.V_R) ** 3 * np.asarray(ow.C_D(f.alpha)), rtol=1e-12, atol=1e-14
    )


def test_lift_perpendicular_drag_opposes_motion():
    """With C_D = 0 the force is perpendicular to the rudder's velocity; with C_L = 0 it is antiparallel."""
    flow = flow_at_rudder(np.array([1.0, -0.7, 0.3]), np.array([0.4, 0.2, -0.9]), delta=0.1, delta0=0.0)
    F_X, F_Y = rudder_force(flow, C_L=1.0, C_D=0.0, rho=1000.0, A_R=0.02)
    np.testing.assert_allclose(F_X * flow.u_R + F_Y * flow.v_R, 0.0, atol=1e-12)
    F_X, F_Y = rudder_force(flow, C_L=0.0, C_D=1.0, rho=1000.0, A_R=0.02)
    cosang = (F_X * flow.u_R + F_Y * flow.v_R) / (np.hypot(F_X, F_Y) * flow.V_R)
    np.testing.assert_allclose(cosang, -1.0, rtol=1e-12)


def _symmetric(ship):
    """KCS with symmetric flow straightening and drift/yaw torque (the defaults' gamma_R+ != gamma_R- and
    F_Q(beta) offset are single-screw asymmetries): k_Hv, k_Hr even, F_Q(beta), F_Q(gamma) odd."""
    c = ship.coefficients[1.0]

    def sym(t, *, odd=False):
        k = np.asarray(t.knots)
        return rj.Table(knots=k, values=0.5 * (np.asarray(t(k)) + np.asarray(t.mirrored(odd=odd)(k))))

    lat = eqx.tree_at(lambda x: (x.k_Hv, x.k_Hr), c.lateral, (sym(c.lateral.k_Hv), sym(c.lateral.k_Hr)))
    torque = eqx.tree_at(
        lambda x: (x.F_Q_beta, x.F_Q_gamma), c.torque, (sym(c.torque.F_Q_beta, odd=True), sym(c.torque.F_Q_gamma, odd=True))
    )
    return rj.Coefficients(w_T=c.w_T, longitudinal=lat, lateral=lat, torque=torque)


def test_mirrored_inputs_give_mirrored_forces(kcs, rng):
    """For symmetric tables: (u, -v, -r, n, -delta) gives (F_X, -F_Y, -F_Q)."""
    c = _symmetric(kcs)
    for k in (c.lateral.k_Hv, c.lateral.k_Hr):
        x = np.linspace(-3, 3, 101)
        np.testing.assert_allclose(np.asarray(k(x)), np.asarray(k(-x)), rtol=1e-14)
    m = 200
    p = dict(
        u=rng.uniform(-1.5, 1.5, m),
        v=rng.uniform(-0.4, 0.4, m),
        r=rng.uniform(-0.3, 0.3, m),
        n=rng.uniform(-12, 12, m),
        delta=rng.uniform(-40, 40, m),
    )
    for model in ("2.9", "5.3", "5.12"):
        a = rj.rudder_forces(kcs, c, **p, torque_model=model)
        b = rj.rudder_forces(kcs, c, u=p["u"], v=-p["v"], r=-p["r"], n=p["n"], delta=-p["delta"], torque_model=model)
        np.testing.assert_allclose(np.asarray(b.F_X), np.asarray(a.F_X), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.asarray(b.F_Y), -np.asarray(a.F_Y), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.asarray(b.F_Q), -np.asarray(a.F_Q), rtol=1e-10, atol=1e-12)


def test_open_water_table_is_symmetric(kcs):
    ow = kcs.rudder.open_water
    a = np.deg2rad(np.linspace(-180, 180, 721))
    np.testing.assert_allclose(np.asarray(ow.C_L(-a)), -np.asarray(ow.C_L(a)), atol=1e-12)
    np.testing.assert_allclose(np.asarray(ow.C_D(-a)), np.asarray(ow.C_D(a)), atol=1e-12)
    np.testing.assert_allclose(np.asarray(ow.c_P(-a)), np.asarray(ow.c_P(a)), atol=1e-12)


def asymmetric(c):
    """Every table of the lateral set and of the torque made asymmetric, delta0 != 0."""
    knots = np.deg2rad(np.arange(-180.0, 180.0, 20.0))
    tab = lambda base, a, ph: rj.Table(knots=knots, values=base + a * np.sin(knots + ph))  # noqa: E731
    lat = eqx.tree_at(
        lambda x: (x.K_m, x.zeta, x.uplift, x.delta0),
        c.lateral,
        (tab(0.6, 0.1, 0.4), tab(0.95, 0.05, 1.0), tab(1.2, 0.3, 0.2), np.asarray(np.deg2rad(1.5))),
    )
    t = c.torque
    torque = type(t)(
        c_P_eps=tab(-0.05, 0.05, 0.3),
        c_P_alpha=tab(0.0, 0.05, 0.7),
        F_Q_beta=tab(0.02, 0.1, 0.5),
        F_Q_gamma=tab(-0.01, 0.08, 1.1),
        F_Q_eps=tab(0.01, 0.02, 0.9),
    )
    return rj.Coefficients(w_T=c.w_T, longitudinal=lat, lateral=lat, torque=torque)


@pytest.mark.parametrize("torque_model", ["5.3", "5.12"])
def test_twin_rudders_mirror(kcs, rng, torque_model):
    """Appendix 2: with asymmetric tables (K_m, zeta, uplift, k_H, delta0 and every torque table),
    the starboard twin is the mirror of the port one."""
    m = 100
    p = dict(u=rng.uniform(-1.5, 1.5, m), v=rng.uniform(-0.4, 0.4, m), r=rng.uniform(-0.3, 0.3, m))
    n1, n2 = rng.uniform(-12, 12, m), rng.uniform(-12, 12, m)
    d1, d2 = rng.uniform(-35, 35, m), rng.uniform(-35, 35, m)
    c = asymmetric(kcs.coefficients[1.0])
    p["torque_model"] = torque_model
    a = rj.twin_rudder_forces(kcs, c, **p, n_port=n1, n_starboard=n2, delta_port=d1, delta_starboard=d2)
    b = rj.twin_rudder_forces(
        kcs,
        c,
        u=p["u"],
        v=-p["v"],
        r=-p["r"],
        n_port=n2,
        n_starboard=n1,
        delta_port=-d2,
        delta_starboard=-d1,
        torque_model=torque_model,
    )
    for x, y in ((a.port, b.starboard), (a.starboard, b.port)):
        np.testing.assert_allclose(np.asarray(y.F_X), np.asarray(x.F_X), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.asarray(y.F_Y), -np.asarray(x.F_Y), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.asarray(y.F_Q), -np.asarray(x.F_Q), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.asarray(b.F_Y), -np.asarray(a.F_Y), rtol=1e-10, atol=1e-12)
    # a symmetric manoeuvre gives no net lateral force
    s = rj.twin_rudder_forces(kcs, c, u=0.6, v=0.0, r=0.0, n_port=5.0, n_starboard=5.0, delta_port=20.0, delta_starboard=-20.0)
    assert abs(float(s.F_Y)) < 1e-12 * abs(float(s.port.F_Y))
    assert abs(float(s.port.F_Y)) > 0.1


def test_twin_mirroring_is_not_trivial(kcs):
    """Without mirroring, the asymmetric tables would break the symmetry: the test above can fail."""
    c = kcs.coefficients[1.0]
    a = rj.rudder_forces(kcs, c, u=0.6, v=0.1, r=0.0, n=5.0, delta=10.0)
    b = rj.rudder_forces(kcs, c, u=0.6, v=-0.1, r=0.0, n=5.0, delta=-10.0)
    assert abs(float(a.F_Y) + float(b.F_Y)) > 1e-3 * abs(float(a.F_Y))


@pytest.mark.parametrize("delta", [0.0, 10.0, -35.0, 120.0])
def test_zero_inflow_gives_zero_force(kcs, delta):
    f = rj.rudder_forces(kcs, u=0.0, v=0.0, r=0.0, n=0.0, delta=delta)
    for model in ("2.9", "5.3", "5.12"):
        f = rj.rudder_forces(kcs, u=0.0, v=0.0, r=0.0, n=0.0, delta=delta, torque_model=model)
        assert float(f.F_X) == 0.0 and float(f.F_Y) == 0.0 and float(f.F_Q) == 0.0


def test_twin_rudders_jit_and_grad_through_the_mirror(kcs):
    """The mirrored starboard set is built with jnp, so jit and grad w.r.t. the port coefficients work."""
    import jax

    c = asymmetric(kcs.coefficients[1.0])

    def total(c):
        t = rj.twin_rudder_forces(
            kcs, c, u=0.5, v=0.05, r=0.01, n_port=5.0, n_starboard=4.0, delta_port=12.0, delta_starboard=-8.0
        )
        return t.F_Y + t.starboard.F_Q

    g = jax.jit(jax.grad(total))(c)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(g))
    assert float(jax.jit(total)(c)) == pytest.approx(float(total(c)), rel=1e-12)
    assert np.any(np.asarray(g.lateral.K_m.values) != 0)


def test_torque_terms_follow_5_3_and_5_12(kcs):
    """The drift, yaw and propulsion terms of (5.3)/(5.12) have the printed magnitudes."""
    c = asymmetric(kcs.coefficients[1.0])
    u, v, r, n, d = 0.45, -0.06, 0.03, 3.5, 14.0
    rho, A, ch, L, D = (float(x) for x in (kcs.rho, kcs.rudder.A_R, kcs.rudder.chord, kcs.L_pp, kcs.propeller.D_P))
    f29 = rj.rudder_forces(kcs, c, u=u, v=v, r=r, n=n, delta=d, torque_model="2.9")
    f53 = rj.rudder_forces(kcs, c, u=u, v=v, r=r, n=n, delta=d, torque_model="5.3")
    f512 = rj.rudder_forces(kcs, c, u=u, v=v, r=r, n=n, delta=d, torque_model="5.12")
    beta, gamma, es = np.arctan2(-v, u), np.arctan2(0.5 * r * L, u), float(f53.eps_star)
    t = c.torque
    drift = 0.5 * rho * A * ch * (u * u + v * v) * float(t.F_Q_beta(beta))
    yaw = 0.5 * rho * A * ch * (u * u + (0.5 * r * L) ** 2) * float(t.F_Q_gamma(gamma))
    F_Y, base = float(f53.F_Y), float(f29.F_Q)
    assert float(f53.F_Q) == pytest.approx(base + F_Y * float(t.c_P_eps(es)) * ch + drift + yaw, rel=1e-12)
    prop = rho * n * n * D**5 * float(t.F_Q_eps(es))
    want = base + F_Y * float(t.c_P_alpha(f512.alpha)) * ch + drift + yaw + prop
    assert float(f512.F_Q) == pytest.approx(want, rel=1e-12)
    assert abs(drift) > 1e-4 * abs(base) and abs(yaw) > 1e-4 * abs(base) and abs(prop) > 1e-4 * abs(base)


def test_combined_torque_model_reduces_to_5_3_and_5_12(kcs):
    """'combined' is (5.3) where c_P(alpha) = F_Q(eps*) = 0 and (5.12) where c_P(eps*) = 0."""
    import equinox as eqx

    from rudderjax.tables import Table

    c = kcs.coefficients[1.0]
    extra = (Table.from_degrees([-180, 0, 90], [0.02, -0.05, 0.03]), Table.constant(1e-3), Table.constant(0.01))
    t = eqx.tree_at(lambda x: (x.torque.c_P_alpha, x.torque.F_Q_eps, x.torque.F_Q_beta), c, extra)
    u, v, r, n, d = (
        np.array([0.5, -0.3]),
        np.array([0.05, 0.01]),
        np.array([0.01, -0.02]),
        np.array([5.0, 4.0]),
        np.array([0.2, -0.3]),
    )
    no_512 = eqx.tree_at(lambda x: (x.torque.c_P_alpha, x.torque.F_Q_eps), t, (Table.constant(0.0), Table.constant(0.0)))
    no_53 = eqx.tree_at(lambda x: x.torque.c_P_eps, t, Table.constant(0.0))
    np.testing.assert_allclose(
        rj.evaluate(kcs, no_512, u, v, r, n, d, torque_model="combined").F_Q,
        rj.evaluate(kcs, no_512, u, v, r, n, d, torque_model="5.3").F_Q,
        rtol=1e-13,
    )
    np.testing.assert_allclose(
        rj.evaluate(kcs, no_53, u, v, r, n, d, torque_model="combined").F_Q,
        rj.evaluate(kcs, no_53, u, v, r, n, d, torque_model="5.12").F_Q,
        rtol=1e-13,
    )
