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
