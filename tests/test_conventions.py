"""The sign conventions written in docs/model.md, tested once each."""

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.kinematics import apparent_loading_angle, drift_angle, quadrant, yaw_angle


def test_drift_and_yaw_angle_signs():
    assert float(drift_angle(1.0, 0.1)) < 0  # v > 0 (to starboard) gives beta < 0, (2.1)
    assert abs(float(drift_angle(-1.0, 0.0))) == pytest.approx(np.pi)  # moving astern: |beta| = 180 deg
    assert float(yaw_angle(1.0, 0.1, L_pp=4.0)) > 0  # r > 0 (bow to starboard), (2.2)
    assert float(apparent_loading_angle(1.0, 0.0, D_P=0.15)) == pytest.approx(np.pi / 2)
    assert float(apparent_loading_angle(0.0, -1.0, D_P=0.15)) == pytest.approx(np.pi)


def test_quadrants_as_the_paper_bounds_them():
    u = np.array([1.0, 0.0, 1.0, 0.0, -1.0, -1.0, -1.0, 0.0])
    n = np.array([1.0, 0.0, -1.0, -1.0, 0.0, -1.0, 1.0, 1.0])
    np.testing.assert_array_equal(np.asarray(quadrant(u, n)), [1, 1, 2, 2, 3, 3, 4, 1])


def test_positive_rudder_angle_pushes_the_stern_to_starboard(kcs):
    """delta > 0 (trailing edge to port) ahead: lift to starboard (F_Y > 0), drag aft (F_X < 0)."""
    f = rj.rudder_forces(kcs, u=0.6, v=0.0, r=0.0, n=5.0, delta=10.0)
    assert float(f.F_Y) > 0 and float(f.F_X) < 0
    assert float(f.u_R) > 0 and float(f.alpha) == pytest.approx(np.deg2rad(10.0))


def test_astern_flow_reverses_the_lift(kcs):
    """Moving astern with the propeller stopped, delta > 0 pushes the rudder to port, drag forward."""
    f = rj.rudder_forces(kcs, u=-0.6, v=0.0, r=0.0, n=0.0, delta=10.0)
    assert float(f.F_Y) < 0 and float(f.F_X) > 0 and float(f.u_R) < 0
    assert abs(float(f.beta_R)) == pytest.approx(np.pi)


def test_sway_to_port_acts_like_positive_rudder(kcs):
    """v < 0 (ship moving to port) gives beta_R > 0: the flow meets the rudder as if delta > 0."""
    f = rj.rudder_forces(kcs, u=0.6, v=-0.1, r=0.0, n=5.0, delta=0.0)
    assert float(f.beta_R) > 0 and float(f.F_Y) > 0


def test_torque_sign_restoring_for_centre_of_pressure_aft_of_stock(kcs):
    """(2.9): F_Q = c_P c F_Y > 0 reduces delta when the centre of pressure lies aft of the stock."""
    f = rj.rudder_forces(kcs, u=0.6, v=0.0, r=0.0, n=0.0, delta=30.0, torque_model="2.9")
    c_P = float(kcs.rudder.open_water.c_P(np.deg2rad(30.0)))
    assert c_P > 0 and float(f.F_Y) > 0 and float(f.F_Q) > 0
    assert float(f.F_Q) == pytest.approx(c_P * float(kcs.rudder.chord) * float(f.F_Y), rel=1e-12)


def test_torque_forms(kcs):
    """(5.3) adds c_P(eps*) and the drift/yaw terms; (5.12) replaces c_P(eps*) by c_P(alpha) and adds F_Q(eps*).
    Checked with the drift/yaw tables at zero (the default F_Q(beta) has an offset), so that (5.3) is (2.9)
    plus the c_P(eps*) shift alone and (5.12) is (2.9)."""
    import equinox as eqx

    zero = rj.Table.constant(0.0)
    c = eqx.tree_at(lambda x: (x.torque.F_Q_beta, x.torque.F_Q_gamma), kcs.coefficients[1.0], (zero, zero))
    u, v, r, n, d = 0.5, 0.05, 0.02, 4.0, 12.0
    f29 = rj.rudder_forces(kcs, c, u=u, v=v, r=r, n=n, delta=d, torque_model="2.9")
    f53 = rj.rudder_forces(kcs, c, u=u, v=v, r=r, n=n, delta=d, torque_model="5.3")
    f512 = rj.rudder_forces(kcs, c, u=u, v=v, r=r, n=n, delta=d, torque_model="5.12")
    chord = float(kcs.rudder.chord)
    shift = float(c.torque.c_P_eps(f53.eps_star))
    assert float(f53.F_Q) == pytest.approx(float(f29.F_Q) + shift * chord * float(f53.F_Y), rel=1e-12)
    assert float(f512.F_Q) == pytest.approx(float(f29.F_Q), rel=1e-12)  # c_P(alpha), F_Q(...) null by default
    with pytest.raises(ValueError, match="torque_model"):
        rj.rudder_forces(kcs, c, u=u, v=v, r=r, n=n, delta=d, torque_model="9.9")


def test_atan2_values_and_gradients_at_signed_zeros_and_on_the_diagonal():
    import jax

    from rudderjax._numerics import safe_atan2

    for y, x in [(0.0, 1.0), (-0.0, 1.0), (1.0, 1.0), (-1.0, -1.0), (2.0, -2.0), (0.3, 0.0), (-0.0, -1.0)]:
        assert float(safe_atan2(y, x)) == pytest.approx(float(np.arctan2(y, x)), abs=1e-15)
        gy, gx = jax.grad(safe_atan2, argnums=(0, 1))(y, x)
        r2 = x * x + y * y
        assert float(gy) == pytest.approx(x / r2, abs=1e-12), (y, x)
        assert float(gx) == pytest.approx(-y / r2, abs=1e-12), (y, x)
    assert np.isnan(float(safe_atan2(np.nan, 1.0)))


def test_force_gradient_at_zero_sway_matches_central_difference(kcs):
    import jax

    f = lambda v: rj.rudder_forces(kcs, u=2.0, v=v, r=0.0, n=10.0, delta=0.0).F_Y  # noqa: E731
    h = 1e-6
    fd = (float(f(h)) - float(f(-h))) / (2 * h)
    assert float(jax.grad(f)(0.0)) == pytest.approx(fd, rel=2e-2)
    assert float(jax.grad(f)(-0.0)) == pytest.approx(fd, rel=2e-2)
