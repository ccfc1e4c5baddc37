"""Gradients: against central differences at random points, and finite at every singular point."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import rudderjax as rj

COMPONENTS = ("F_X", "F_Y", "F_Q")


def random_points(rng, count):
    """Operating points in all four quadrants, away from the exact singular points."""
    q = rng.integers(1, 5, count)
    su = np.where(q <= 2, 1.0, -1.0)
    sn = np.where((q == 1) | (q == 4), 1.0, -1.0)
    return dict(
        u=su * rng.uniform(0.05, 1.5, count),
        v=rng.uniform(-0.3, 0.3, count),
        r=rng.uniform(-0.2, 0.2, count),
        n=sn * rng.uniform(0.5, 15.0, count),
        delta=rng.uniform(-35.0, 35.0, count),
    )


@pytest.mark.parametrize("torque_model", ["2.9", "5.3", "5.12"])
def test_input_gradients_match_central_differences(kcs, rng, torque_model):
    pts = random_points(rng, 12)
    for i in range(12):
        x = tuple(float(pts[k][i]) for k in ("u", "v", "r", "n", "delta"))

        def f(u, v, r, n, delta):
            out = rj.rudder_forces(kcs, u=u, v=v, r=r, n=n, delta=delta, torque_model=torque_model)
            return jnp.stack([out.F_X, out.F_Y, out.F_Q])

        check_grads(f, x, order=1, modes=("fwd", "rev"), eps=1e-6, atol=1e-5, rtol=1e-5)


def _torque_active(c):
    """Switch on every torque table (null by default) so that their gradients are not trivially zero."""
    t = c.torque
    knots = np.deg2rad(np.arange(-180.0, 180.0, 30.0))
    tab = lambda a: rj.Table(knots=knots, values=a * np.sin(knots + 0.3))  # noqa: E731
    return type(c)(
        w_T=c.w_T,
        longitudinal=c.longitudinal,
        lateral=c.lateral,
        torque=type(t)(c_P_eps=t.c_P_eps, c_P_alpha=tab(0.05), F_Q_beta=tab(0.1), F_Q_gamma=tab(0.1), F_Q_eps=tab(0.01)),
    )


@pytest.mark.parametrize("torque_model", ["5.3", "5.12"])
def test_coefficient_gradients_match_central_differences(kcs, rng, torque_model):
    """d(loss)/d(every tabulated value, knot and scalar) by jax.grad equals central differences."""
    pts = {k: jnp.asarray(v) for k, v in random_points(rng, 64).items()}
    c0 = _torque_active(kcs.coefficients[1.0])
    weights = jnp.asarray(rng.normal(size=(3, 64)))

    def loss(c):
        out = rj.evaluate(kcs, c, pts["u"], pts["v"], pts["r"], pts["n"], jnp.deg2rad(pts["delta"]), torque_model=torque_model)
        return jnp.sum(weights * jnp.stack([out.F_X, out.F_Y, out.F_Q]))

    grads = jax.grad(loss)(c0)
    leaves, treedef = jax.tree_util.tree_flatten(c0)
    g_leaves = jax.tree_util.tree_leaves(grads)
    assert len(leaves) == len(g_leaves)
    h = 1e-6
    checked = 0
    for li, (leaf, g) in enumerate(zip(leaves, g_leaves)):
        leaf = np.asarray(leaf, float)
        g = np.asarray(g)
        assert np.all(np.isfinite(g))
        flat = leaf.ravel()
        for j in rng.choice(flat.size, size=min(3, flat.size), replace=False):

            def at(delta_value):
                p = flat.copy()
                p[j] += delta_value
                new = list(leaves)
                new[li] = p.reshape(leaf.shape)
                return float(loss(jax.tree_util.tree_unflatten(treedef, new)))

            fd = (at(h) - at(-h)) / (2 * h)
            assert g.ravel()[j] == pytest.approx(fd, rel=1e-5, abs=1e-7), (li, j)
            checked += 1
    assert checked > 40


def test_gradient_reaches_every_inflow_coefficient(kcs, rng):
    """No coefficient of the inflow is disconnected: each table has a non-zero gradient somewhere."""
    pts = {k: jnp.asarray(v) for k, v in random_points(rng, 400).items()}
    c0 = kcs.coefficients[1.0]

    def loss(c):
        out = rj.evaluate(kcs, c, pts["u"], pts["v"], pts["r"], pts["n"], jnp.deg2rad(pts["delta"]))
        return jnp.sum(out.F_X**2 + out.F_Y**2 + out.F_Q**2)

    g = jax.grad(loss)(c0)
    for direction in ("longitudinal", "lateral"):
        gd = getattr(g, direction)
        for name in ("K_m", "zeta", "k_Hv", "k_Hr", "uplift"):
            assert np.any(np.asarray(getattr(gd, name).values) != 0), (direction, name)
        for name in ("eta", "delta0"):
            assert float(getattr(gd, name)) != 0, (direction, name)
    assert np.any(np.asarray(g.w_T.values) != 0)
    assert np.any(np.asarray(g.torque.c_P_eps.values) != 0)


SINGULAR = {
    "u = 0": (0.0, 0.02, 0.01, 5.0, 10.0),
    "n = 0 ahead": (0.5, 0.02, 0.01, 0.0, 10.0),
    "n = 0 astern": (-0.5, 0.02, 0.01, 0.0, 10.0),
    "u = n = 0": (0.0, 0.02, 0.01, 0.0, 10.0),
    "bollard pull ahead": (0.0, 0.0, 0.0, 5.0, 10.0),
    "bollard pull astern": (0.0, 0.0, 0.0, -5.0, 10.0),
    "V_R = 0 (all zero)": (0.0, 0.0, 0.0, 0.0, 10.0),
    "beta_R = +180": (-0.5, 0.0, 0.0, 0.0, 10.0),
    "beta_R = -180": (-0.5, -0.0, 0.0, 0.0, -10.0),
    "delta = 0, v = r = 0": (0.6, 0.0, 0.0, 5.0, 0.0),
}


@pytest.mark.parametrize("name", list(SINGULAR))
def test_finite_values_and_gradients_at_singular_points(kcs, name):
    x = tuple(jnp.asarray(a) for a in SINGULAR[name])

    def f(c, u, v, r, n, delta):
        out = rj.evaluate(kcs, c, u, v, r, n, jnp.deg2rad(delta))
        return jnp.stack([out.F_X, out.F_Y, out.F_Q, out.u_R])

    c0 = kcs.coefficients[1.0]
    assert np.all(np.isfinite(np.asarray(f(c0, *x))))
    for k in range(4):
        g = jax.grad(lambda *a: f(*a)[k], argnums=(0, 1, 2, 3, 4, 5))(c0, *x)
        for leaf in jax.tree_util.tree_leaves(g):
            assert np.all(np.isfinite(np.asarray(leaf))), (name, k)
    gs = jax.grad(lambda s: rj.evaluate(s, c0, *x[:4], jnp.deg2rad(x[4])).F_Y)(kcs)
    assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree_util.tree_leaves(gs))


def test_finite_gradient_where_u_R_changes_sign(kcs):
    """At the zero of u_R in quadrant 4 (with v = r = 0, so V_R = 0 too) values and gradients are finite."""

    def u_R(n):
        return float(rj.rudder_forces(kcs, u=-0.3, v=0.0, r=0.0, n=n, delta=5.0).u_R)

    a, b = 0.5, 40.0
    assert u_R(a) * u_R(b) < 0
    for _ in range(200):
        m = 0.5 * (a + b)
        a, b = (m, b) if u_R(a) * u_R(m) > 0 else (a, m)
    for n in (a, b):
        g = jax.grad(lambda nn: rj.rudder_forces(kcs, u=-0.3, v=0.0, r=0.0, n=nn, delta=5.0).F_Y)(n)
        assert np.isfinite(float(g))


def _tiny_points(tiny):
    """Operating points where some or all of u, v, r, n are +-tiny (their squares underflow), delta 10 deg."""
    base = np.array([0.5, 0.02, 0.01, 5.0])
    rows = []
    for sign in (1.0, -1.0):
        rows.append(np.full(4, sign * tiny))  # everything tiny: u = n = 0 in all but name
        for k in range(4):
            one = base.copy()
            one[k] = sign * tiny
            rows.append(one)
            rest = np.full(4, sign * tiny)
            rest[k] = base[k]
            rows.append(rest)
    return np.array(rows)


_UNDERFLOW = r"""
import sys, jax, numpy as np, jax.numpy as jnp
if sys.argv[1] == "float64":
    jax.config.update("jax_enable_x64", True)
import rudderjax as rj
from test_gradients import _tiny_points
ship = rj.load_ship("kcs")
c = rj.select_coefficients(ship.coefficients)
pts = jnp.asarray(_tiny_points(float(sys.argv[2])))
def forces(x):
    f = rj.evaluate(ship, c, x[0], x[1], x[2], x[3], jnp.deg2rad(10.0))
    return jnp.stack([f.F_X, f.F_Y, f.F_Q, f.u_R])
values, jac = jax.vmap(forces)(pts), jax.vmap(jax.jacrev(forces))(pts)
assert values.dtype == jac.dtype == jnp.dtype(sys.argv[1]), (values.dtype, jac.dtype)
assert np.all(np.isfinite(np.asarray(values))), "values"
bad = np.argwhere(~np.isfinite(np.asarray(jac)))
assert bad.size == 0, f"non-finite gradients at {pts[bad[:, 0]]}"
"""


@pytest.mark.parametrize("dtype, tiny", [("float64", "1e-300"), ("float32", "1e-19")])
def test_finite_gradients_where_squares_underflow(dtype, tiny):
    """Inputs whose squares underflow (1e-300 in float64, 1e-19 in float32; the library's own dtype, x64 on
    or off): values and the Jacobian with respect to u, v, r, n are finite."""
    import subprocess
    import sys
    from pathlib import Path

    env = {**__import__("os").environ, "PYTHONPATH": str(Path(__file__).parent)}
    out = subprocess.run([sys.executable, "-c", _UNDERFLOW, dtype, tiny], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr[-2000:]


def test_angle_and_norm_gradients_stay_right_at_tiny_scales():
    """atan2 and the norm are scale-free: at 2^-1000 (1e-301) the gradients are those at 1 times 2^1000."""
    from rudderjax.forces import flow_at_rudder
    from rudderjax.kinematics import drift_angle

    tiny = 2.0**-1000
    for y, x in ((1.0, 1.0), (-0.3, 0.8), (0.0, -1.0), (2.0, 0.0)):
        g1 = np.array(jax.grad(drift_angle, argnums=(0, 1))(x, -y))
        gt = np.array(jax.grad(drift_angle, argnums=(0, 1))(tiny * x, -tiny * y))
        np.testing.assert_allclose(gt * tiny, g1, rtol=1e-12)
        assert float(drift_angle(tiny * x, -tiny * y)) == float(drift_angle(x, -y))

    def speed(u_R, v_R):
        return flow_at_rudder(u_R, v_R, delta=0.0, delta0=0.0).V_R

    for u_R, v_R in ((3e-300, 4e-300), (1e-160, -1e-160)):
        assert float(speed(u_R, v_R)) == pytest.approx(np.hypot(u_R, v_R), rel=1e-14)
        g = np.array(jax.grad(speed, argnums=(0, 1))(u_R, v_R))
        np.testing.assert_allclose(g, np.array([u_R, v_R]) / np.hypot(u_R, v_R), rtol=1e-12)


def test_atan2_derivative_is_the_analytic_one_at_every_scale():
    """d atan2(y, x) = (x dy - y dx) / (x^2 + y^2), written without squares: the library's atan2 gives it in
    reverse mode to round-off for random magnitudes from 1e-300 (squares underflow) to 1e5 in both arguments
    (so also of very different scales), and at two signed-zero points."""
    from rudderjax._numerics import safe_atan2

    rng = np.random.default_rng(3)
    mags = 10.0 ** rng.uniform(-300, 5, (2, 2000))
    y, x = mags * rng.choice([-1.0, 1.0], mags.shape)
    gy, gx = jax.vmap(jax.grad(safe_atan2, argnums=(0, 1)))(jnp.asarray(y), jnp.asarray(x))
    m = np.maximum(np.abs(x), np.abs(y))
    yn, xn = y / m, x / m  # scaled to 1: the analytic derivative without underflow
    norm2 = xn**2 + yn**2
    np.testing.assert_allclose(np.asarray(gy) * m, xn / norm2, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(np.asarray(gx) * m, -yn / norm2, rtol=1e-13, atol=1e-300)
    assert float(jax.grad(safe_atan2)(0.0, 1.0)) == 1.0 and float(jax.grad(safe_atan2)(-0.0, -1.0)) == -1.0
