"""jit, vmap and a plain Python loop agree; float32 and float64 both run."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np

import rudderjax as rj
from rudderjax.inflow import longitudinal_inflow


def test_jit_vmap_loop_agree(kcs, rng):
    m = 50
    pts = dict(
        u=rng.uniform(-1.5, 1.5, m),
        v=rng.uniform(-0.3, 0.3, m),
        r=rng.uniform(-0.2, 0.2, m),
        n=rng.uniform(-12, 12, m),
        delta=rng.uniform(-35, 35, m),
    )
    pts["u"][:5] = 0.0
    pts["n"][5:10] = 0.0
    c = kcs.coefficients[1.0]

    def one(u, v, r, n, d):
        out = rj.evaluate(kcs, c, u, v, r, n, jnp.deg2rad(d))
        return jnp.stack([out.F_X, out.F_Y, out.F_Q, out.u_R, out.v_R])

    args = [jnp.asarray(pts[k]) for k in ("u", "v", "r", "n", "delta")]
    broadcast = np.asarray(one(*args)).T
    vmapped = np.asarray(jax.vmap(one)(*args))
    jitted_vmap = np.asarray(jax.jit(jax.vmap(one))(*args))
    loop = np.array([np.asarray(one(*(float(a[i]) for a in args))) for i in range(m)])
    np.testing.assert_allclose(vmapped, loop, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(jitted_vmap, loop, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(broadcast, loop, rtol=1e-13, atol=1e-15)


def test_vmap_over_coefficients(kcs):
    """A batch of coefficient sets (e.g. an ensemble for a sensitivity study) vmaps like the inputs."""
    c = kcs.coefficients[1.0]
    etas = jnp.linspace(0.5, 1.0, 6)

    def with_eta(eta):
        lat = rj.InflowCoefficients(**{**c.lateral.__dict__, "eta": eta})
        cc = rj.Coefficients(w_T=c.w_T, longitudinal=c.longitudinal, lateral=lat, torque=c.torque)
        return rj.evaluate(kcs, cc, 0.5, 0.0, 0.0, 5.0, 0.2).F_Y

    batched = np.asarray(jax.vmap(with_eta)(etas))
    looped = np.array([float(with_eta(e)) for e in etas])
    np.testing.assert_allclose(batched, looped, rtol=1e-13)
    assert np.all(np.diff(batched) > 0)  # more of the rudder in the jet, more lift


def test_inflow_broadcasts_over_arrays():
    u = np.linspace(-1, 1, 5)[:, None]
    n = np.linspace(-10, 10, 7)[None, :]
    out = longitudinal_inflow(u, n, D_P=0.15, w_T=0.3, zeta=0.95, K_m=0.6, eta=0.8, C_T=0.2, uplift=1.2)
    assert out.shape == (5, 7)


_FLOAT32_SCRIPT = r"""
import json, jax, numpy as np
import rudderjax as rj
assert not jax.config.jax_enable_x64
s = rj.load_ship("kcs")
u, n = np.array([0.6, 0.0, -0.3, 0.2]), np.array([5.0, 5.0, 5.0, -5.0])
f = rj.rudder_forces(s, u=u, v=0.02, r=0.01, n=n, delta=10.0)
g = jax.grad(lambda u: rj.rudder_forces(s, u=u, v=0.02, r=0.01, n=5.0, delta=10.0).F_Y)(np.float32(0.6))
print(json.dumps({"dtype": str(f.F_Y.dtype), "F_Y": [float(x) for x in f.F_Y], "grad": float(g)}))
"""


def test_float32_runs_and_agrees_with_float64(kcs):
    out = subprocess.run([sys.executable, "-c", _FLOAT32_SCRIPT], capture_output=True, text=True, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["dtype"] == "float32"
    f64 = rj.rudder_forces(kcs, u=np.array([0.6, 0.0, -0.3, 0.2]), v=0.02, r=0.01, n=np.array([5.0, 5.0, 5.0, -5.0]), delta=10.0)
    assert f64.F_Y.dtype == np.float64
    np.testing.assert_allclose(res["F_Y"], np.asarray(f64.F_Y), rtol=1e-4, atol=1e-6)
    g64 = jax.grad(lambda u: rj.rudder_forces(kcs, u=u, v=0.02, r=0.01, n=5.0, delta=10.0).F_Y)(0.6)
    assert res["grad"] == __import__("pytest").approx(float(g64), rel=1e-3)
