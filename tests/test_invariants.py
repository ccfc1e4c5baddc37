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
    """KCS with symmetric flow straightening (the defaults' gamma_R+ != gamma_R- is a single-screw asymmetry)."""
    c = ship.coefficients[1.0]
    sym = lambda t: rj.Table(
        knots=np.asarray(t.knots), values=0.5 * (np.asarray(t.values) + np.asarray(t.mirrored().values))
    )  # noqa: E731
    lat = eqx.tree_at(lambda x: (x.k_Hv, x.k_Hr), c.lateral, (sym(c.lateral.k_Hv), sym(c.lateral.k_Hr)))
    return rj.Coefficients(w_T=c.w_T, longitudinal=lat, lateral=lat, torque=c.torque)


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


def test_twin_rudders_mirror(kcs, rng):
    """Appendix 2: with the asymmetric default tables, the starboard twin is the mirror of the port one."""
    m = 100
    p = dict(u=rng.uniform(-1.5, 1.5, m), v=rng.uniform(-0.4, 0.4, m), r=rng.uniform(-0.3, 0.3, m))
    n1, n2 = rng.uniform(-12, 12, m), rng.uniform(-12, 12, m)
    d1, d2 = rng.uniform(-35, 35, m), rng.uniform(-35, 35, m)
    c = kcs.coefficients[1.0]
    c = eqx.tree_at(lambda x: x.lateral.delta0, c, np.asarray(np.deg2rad(1.5)))
    a = rj.twin_rudder_forces(kcs, c, **p, n_port=n1, n_starboard=n2, delta_port=d1, delta_starboard=d2)
    b = rj.twin_rudder_forces(
        kcs, c, u=p["u"], v=-p["v"], r=-p["r"], n_port=n2, n_starboard=n1, delta_port=-d2, delta_starboard=-d1
    )
    for x, y in ((a.port, b.starboard), (a.starboard, b.port)):
        np.testing.assert_allclose(np.asarray(y.F_X), np.asarray(x.F_X), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.asarray(y.F_Y), -np.asarray(x.F_Y), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(np.asarray(y.F_Q), -np.asarray(x.F_Q), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.asarray(b.F_Y), -np.asarray(a.F_Y), rtol=1e-10, atol=1e-12)
    # a symmetric manoeuvre gives no net lateral force
    s = rj.twin_rudder_forces(
        kcs, c, u=0.6, v=0.0, r=0.0, n_port=5.0, n_starboard=5.0, delta_port=20.0, delta_starboard=-20.0
    )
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
