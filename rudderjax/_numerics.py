"""Numerical primitives shared by every module: the guards, the float dtype, the RK4 step.

Every quadrant branch of the model is selected with ``jnp.where``. A ``where`` that guards a
``sqrt``, ``arctan2`` or division must also keep the *unselected* branch finite, or its gradient is
NaN even though its value is discarded (the "double-where" trick, as in jax-md
``jax_md/util.py:safe_mask``). All such guards live here, once; so do :func:`as_real` (an array of
the default float dtype) and :func:`rk4_step` (the classical Runge-Kutta step of the steering and
manoeuvring integrators).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["as_real", "safe_sqrt", "signed_sqrt", "signed_square", "safe_norm", "safe_atan2", "wrap_angle", "rk4_step"]


def as_real(x):
    """``x`` as an array of the default float dtype (float64 when x64 is on)."""
    return jnp.asarray(x, dtype=jnp.result_type(float))


def safe_sqrt(x):
    """``sqrt(max(x, 0))`` whose gradient is 0 (not inf/NaN) where ``x <= 0``.

    Used where momentum theory has no real solution or the argument is exactly 0 (u = n = 0);
    the clamp at 0 is documented at each call site.
    """
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


def signed_square(x):
    """``x |x|``: the square that keeps the direction of a velocity."""
    return x * jnp.abs(x)


def signed_sqrt(x):
    """``sign(x) sqrt(|x|)``, the inverse of :func:`signed_square`; gradient 0 at ``x = 0``.

    The true derivative is infinite at 0 (u_R has a vertical tangent where it changes sign in
    quadrants 2 and 4); we return 0 there so that a loss stays finite.
    """
    nonzero = x != 0
    return jnp.where(nonzero, jnp.sign(x) * jnp.sqrt(jnp.where(nonzero, jnp.abs(x), 1.0)), 0.0)


def _underflow_scale(m):
    """A power of two ``s`` for magnitudes ``m >= 0``: exactly 1 where ``m * m`` is a normal number, and
    about ``1 / m`` where it would underflow (``m`` below 2^-408, about 1e-123, in float64; 2^-50 in float32).

    Multiplying by a power of two is exact, so ``sqrt((a s)^2 + (b s)^2) / s`` is the norm bit for bit.
    Where the squares would underflow to 0 (XLA on a CPU also flushes subnormals to 0), the norm's
    derivative ``a / sqrt(a^2 + b^2)`` would be inf or NaN; scaled to about 1 it is not, and the chain rule's
    factors stay normal numbers. Used by :func:`safe_norm` only (:func:`safe_atan2` needs no scale).
    """
    fi = jnp.finfo(jnp.result_type(m))
    small = m < 2.0 ** int(0.4 * fi.minexp)
    _, exponent = jnp.frexp(jnp.where(small, m, 1.0))
    one = jnp.ones_like(m)
    return jax.lax.stop_gradient(jnp.where(small, jnp.ldexp(one, -exponent), one))


def safe_norm(x, y):
    """``sqrt(x**2 + y**2)``, 0 with zero gradient at the origin (u = n = 0, V_R = 0).

    Inputs so small that their squares underflow are rescaled by a power of two first
    (:func:`_underflow_scale`), so that the value and the gradient stay right and finite there.
    """
    s = _underflow_scale(jnp.maximum(jnp.abs(x), jnp.abs(y)))
    xs, ys = x * s, y * s
    # one expression for both: where s = 1 the products and the division by s are exact, so a
    # normal-sized case gives the plain expression's value and gradient bit for bit (checked against
    # the two-branch form on 4000 magnitudes from 1e-320 to 1e5), in half the operations
    return safe_sqrt(xs * xs + ys * ys) / s


# Cephes atan (S. L. Moshier): atan(x) = x + x^3 P(x^2)/Q(x^2) on [0, 0.66], relative error ~1e-16.
_ATAN_P = (
    -8.750608600031904122785e-1,
    -1.615753718733365076637e1,
    -7.500855792314704667340e1,
    -1.228866684490136173410e2,
    -6.485021904942025371773e1,
)
_ATAN_Q = (
    2.485846490142306297962e1,
    1.650270098316988542046e2,
    4.328810604912902668951e2,
    4.853903996359136964868e2,
    1.945506571482613964425e2,
)


def _atan_unit(t):
    """atan(t) for 0 <= t <= 1 with a rational approximation (one division, no libm call)."""
    big = t > 0.66
    x = jnp.where(big, (t - 1.0) / (t + 1.0), t)
    z = x * x
    P, Q = _ATAN_P, _ATAN_Q
    p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4]
    q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4]
    r = x * (z * p / q) + x
    return jnp.where(big, 0.25 * jnp.pi + r, r)


@jax.custom_jvp
def _ratio(a, b):
    """``a / b`` whose derivative is ``(da - (a / b) db) / b``: no ``b**2``, which underflows for |b| below
    about 1e-154 in float64 (and overflows as ``b**-2``, the form of JAX's own rule), so the derivative
    of a ratio of two tiny numbers stays finite and right."""
    return a / b


@_ratio.defjvp
def _ratio_jvp(primals, tangents):
    a, b = primals
    ta, tb = tangents
    out = a / b
    return out, (ta - out * tb) / b


def safe_atan2(y, x):
    """Four-quadrant ``arctan2(y, x)`` in [-pi, pi]; 0 with zero gradient at ``x = y = 0``.

    Evaluated with octant reduction and the Cephes rational approximation of atan (within 5e-16 of
    numpy's arctan2; about 9x faster than XLA's float64 arctan2 on a CPU, which calls libm per
    element). The sign of a zero ``y`` is respected (``arctan2(-0., -1) = -pi``), as numpy does;
    both ends of the range are the same direction and every table in the package is periodic.

    The octant's ratio ``min / max`` has a derivative without squares (:func:`_ratio`), so where ``x`` and
    ``y`` are so small that their squares underflow (1e-300) the derivative is finite and right. An
    earlier form rescaled such inputs by a power of two first; the data-dependent scale made XLA repeat
    the loading angle's chain in every pass of the calibration's probe Jacobian, 3x slower
    (docs/performance.md, "The probe Jacobian lost 3.5× and got it back").
    """
    # |x|, |y| through signbit, so that the derivative at -0 has the right sign (d|y|/dy = -1 there)
    ax = jnp.where(jnp.signbit(x), -x, x)
    ay = jnp.where(jnp.signbit(y), -y, y)
    steep = ay > ax
    # one branch each, so that on the diagonal |x| = |y| the gradient is not split between max and min
    mx = jnp.where(steep, ay, ax)
    mn = jnp.where(steep, ax, ay)
    nonzero = mx != 0  # NaN != 0: a NaN argument propagates
    a = _atan_unit(jnp.where(nonzero, _ratio(mn, jnp.where(nonzero, mx, 1.0)), 0.0))
    a = jnp.where(steep, 0.5 * jnp.pi - a, a)
    a = jnp.where(x < 0, jnp.pi - a, a)
    return jnp.where(jnp.signbit(y), -a, a)


def wrap_angle(x):
    """Wrap an angle in radians to [-pi, pi)."""
    return (x + jnp.pi) % (2 * jnp.pi) - jnp.pi


def rk4_step(rhs, t, y, h):
    """One classical Runge-Kutta (RK4) step of length ``h`` from ``(t, y)`` of ``dy/dt = rhs(t, y)``.

    Stage i is evaluated at ``y + c_i h k_(i-1)`` and weighted by ``b_i`` (c = 0, 1/2, 1/2, 1;
    b = 1/6, 1/3, 1/3, 1/6). The stages run in a ``lax.scan`` of their own, so that ``rhs`` appears once
    in the compiled program (compile time).
    """
    c_stage = as_real([0.0, 0.5, 0.5, 1.0])
    b_stage = as_real([1.0, 2.0, 2.0, 1.0]) / 6.0

    def stage(carry, cb):
        k_prev, acc = carry
        ci, bi = cb
        k_i = rhs(t + ci * h, y + ci * h * k_prev)
        return (k_i, acc + bi * k_i), None

    (_, acc), _ = jax.lax.scan(stage, (jnp.zeros_like(y), jnp.zeros_like(y)), (c_stage, b_stage))
    return y + h * acc
