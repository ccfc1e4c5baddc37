"""The calibration's residuals: (model - measured) / sd per component, the smoothness rows, then the prior rows.

Module-level compiled functions of (ship, z, ...): the layout's structure (:class:`Rebuild`), the
torque model, the smoothness weight and the Huber threshold are static arguments.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ..model import evaluate
from ..parameters import constrain

__all__ = ["measured_frame", "normalised_rows", "forces", "residuals", "dense_jacobian", "dtheta_dz"]


def measured_frame(F, pts):
    """The model's (F_X, F_Y, F_Q) (3 x N) in each sample's measured frame: turned by the angle in row 5
    of ``pts`` (delta for a sample measured in rudder axes: F_T = F_X cos + F_Y sin, F_N = -F_X sin +
    F_Y cos; 0 in ship axes); unchanged where ``pts`` has 5 rows (every sample in ship axes)."""
    if pts.shape[0] < 6:
        return F
    c, s = jnp.cos(pts[5]), jnp.sin(pts[5])
    return jnp.stack([c * F[0] + s * F[1], c * F[1] - s * F[0], F[2]])


def normalised_rows(F, meas, w, scale, huber):
    """(F - meas) / scale x w per component (3 x N); through the Huber loss when ``huber`` is a threshold."""
    r = (F - meas) / scale[:, None] * w
    if huber is not None:  # sqrt of the Huber loss, sign kept: least squares on it is Huber
        a = jnp.abs(r)
        tail = jnp.sign(r) * jnp.sqrt(jnp.maximum(2 * huber * a - huber * huber, huber * huber))
        r = jnp.where(a <= huber, r, tail)  # no sqrt at r = 0, where its derivative is not finite
    return r


@functools.partial(jax.jit, static_argnames=("rebuild", "torque_model"))
def forces(ship, z, kind, pts, *, rebuild, torque_model):
    out = evaluate(ship, rebuild(constrain(z, kind)), *pts[:5], torque_model=torque_model)
    return measured_frame(jnp.stack([out.F_X, out.F_Y, out.F_Q]), pts)


def _residuals_fn(ship, z, kind, smooth, prior, pts, meas, w, scale, smooth_factor, *, rebuild, torque_model, smoothness, huber):
    theta = constrain(z, kind)
    out = evaluate(ship, rebuild(theta), *pts[:5], torque_model=torque_model)
    r = normalised_rows(measured_frame(jnp.stack([out.F_X, out.F_Y, out.F_Q]), pts), meas, w, scale, huber)
    if smooth.shape[0]:
        reg = smoothness * smooth_factor * (theta[smooth[:, 0]] - 2 * theta[smooth[:, 1]] + theta[smooth[:, 2]])
    else:
        reg = jnp.zeros(0)
    idx, U, mu = prior  # the thrust's information on the w_T knots it identifies: U (theta[idx] - mu)
    return jnp.concatenate([r.ravel(), reg, U @ (theta[idx] - mu)])


_STATIC = ("rebuild", "torque_model", "smoothness", "huber")
residuals = jax.jit(_residuals_fn, static_argnames=_STATIC)
dense_jacobian = jax.jit(jax.jacfwd(_residuals_fn, argnums=1), static_argnames=_STATIC)
dtheta_dz = jax.jit(jax.vmap(jax.grad(constrain)))
