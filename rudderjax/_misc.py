"""Numerically safe primitives shared by the physics modules.

Every quadrant branch of the model is selected with ``jnp.where``. A ``where`` that guards a
``sqrt``, ``arctan2`` or division must also keep the *unselected* branch finite, or its gradient is
NaN even though its value is discarded (the "double-where" trick, as in jax-md
``jax_md/util.py:safe_mask``). All such guards live here, once.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["safe_sqrt", "signed_sqrt", "signed_square", "safe_norm", "safe_atan2", "wrap_angle"]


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


def safe_norm(x, y):
    """``sqrt(x**2 + y**2)``, 0 with zero gradient at the origin (u = n = 0, V_R = 0)."""
    return safe_sqrt(x * x + y * y)


def safe_atan2(y, x):
    """Four-quadrant ``arctan2(y, x)`` in [-pi, pi]; 0 with zero gradient at ``x = y = 0``.

    The sign of a zero ``y`` is respected (``arctan2(-0., -1) = -pi``), as numpy does; both
    ends of the range are the same direction and every table in the package is periodic.
    """
    origin = (x == 0) & (y == 0)
    return jnp.where(origin, 0.0, jnp.arctan2(jnp.where(origin, 0.0, y), jnp.where(origin, 1.0, x)))


def wrap_angle(x):
    """Wrap an angle in radians to [-pi, pi)."""
    return (x + jnp.pi) % (2 * jnp.pi) - jnp.pi
