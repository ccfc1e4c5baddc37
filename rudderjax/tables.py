"""Tabulated coefficient functions of an angle: knots + values, periodic over 360 degrees.

Every coefficient function of the paper (K_m(delta), zeta(eps*), w_T(eps*), k_Hv(beta),
k_Hr(gamma), the quadrant-4 uplift(eps*), c_P(eps*), F_Q(beta), F_Q(gamma), F_Q(eps*)) and the
open-water C_L, C_D, c_P(alpha) is a :class:`Table`. It is a pytree whose ``values`` (and
``knots``) are arrays, so ``jax.grad`` of a loss reaches every tabulated value.

Interpolation is piecewise linear and periodic: the argument is wrapped into one period that starts
at the first knot, and the last knot connects to the first one shifted by 2 pi. A table with one
knot is a constant. Knots are radians inside; :meth:`Table.from_degrees` converts at the edge.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

__all__ = ["Table"]

TWO_PI = 2.0 * np.pi


class Table(eqx.Module):
    """A periodic, piecewise-linear function of an angle.

    Attributes:
        knots: strictly increasing angles [rad] spanning less than one period (the first knot plus
            2 pi is implied as the closing knot).
        values: function values at the knots, same shape as ``knots``.
    """

    knots: jnp.ndarray
    values: jnp.ndarray
    uniform: bool = eqx.field(static=True)

    def __init__(self, knots, values, uniform: bool | None = None):
        self.knots = knots
        self.values = values
        if uniform is None:
            uniform = _is_uniform(knots)
        self.uniform = bool(uniform)

    def __check_init__(self):
        k = np.asarray(self.knots) if not _is_traced(self.knots) else None
        if k is None:
            return
        if k.ndim != 1 or k.size < 1:
            raise ValueError(f"Table knots must be a non-empty 1-D array, got shape {k.shape}")
        if k.size > 1 and not np.all(np.diff(k) > 0):
            raise ValueError("Table knots must be strictly increasing")
        if k.size > 1 and k[-1] - k[0] >= TWO_PI - 1e-12:
            raise ValueError("Table knots span a full period; drop the duplicated end knot (periodic tables close on themselves)")

    @classmethod
    def from_degrees(cls, knots_deg, values, *, name: str = "table") -> Table:
        """Build a table from knots in degrees; a closing knot equal to first + 360 is dropped.

        Args:
            knots_deg: knots [deg], strictly increasing.
            values: values at the knots.
            name: used in error messages.
        """
        k = np.asarray(knots_deg, dtype=float).ravel()
        v = np.asarray(values, dtype=float).ravel()
        if k.shape != v.shape:
            raise ValueError(f"{name}: {k.size} knots but {v.size} values")
        if not np.all(np.isfinite(k)) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: knots and values must be finite")
        if k.size > 1 and np.isclose(k[-1] - k[0], 360.0):
            if not np.isclose(v[-1], v[0]):
                raise ValueError(
                    f"{name}: the end knots {k[0]} and {k[-1]} deg are the same angle but carry "
                    f"different values {v[0]} and {v[-1]}"
                )
            k, v = k[:-1], v[:-1]
        if k.size > 1 and not np.all(np.diff(k) > 0):
            raise ValueError(f"{name}: knots must be strictly increasing")
        return cls(knots=np.deg2rad(k), values=v)

    @classmethod
    def constant(cls, value: float) -> Table:
        """The null table of a coefficient: one knot, the same value at every angle."""
        return cls(knots=np.zeros(1), values=np.full(1, float(value)))

    def __call__(self, x):
        """Evaluate at angles ``x`` [rad] (any shape, any real value).

        Three code paths, chosen statically, give the same piecewise-linear function: a one-knot
        (null) table is a constant; a table with equally spaced knots over the whole period
        (``uniform``, e.g. the 1-deg open-water and 0.5-deg thrust tables) is indexed arithmetically,
        without a search; any other table uses ``jnp.interp``. Arguments already inside the
        table's period are compared with the knots as they are (no shift), so that in float32 a
        point 1e-7 rad on one side of a knot is not put on the other side. For a uniform table only
        the first knot and the knot count matter: moving one interior knot does not make it irregular.
        """
        knots = jnp.asarray(self.knots)
        values = jnp.asarray(self.values)
        x = jnp.asarray(x)
        n = knots.shape[0]
        if n == 1:
            return jnp.broadcast_to(values[0], x.shape).astype(jnp.result_type(values, x))
        k0 = knots[0]
        inside = (x >= k0) & (x < k0 + TWO_PI)
        xw = jnp.where(inside, x, k0 + jnp.mod(x - k0, TWO_PI))
        xp = jnp.concatenate([knots, k0[None] + TWO_PI])
        fp = jnp.concatenate([values, values[:1]])
        if not self.uniform:
            return jnp.interp(xw, xp, fp)
        i = jnp.clip(jnp.floor((xw - k0) * (n / TWO_PI)).astype(jnp.int32), 0, n - 1)
        # the floor can be one cell off within rounding of a knot: settle it by comparison
        i = jnp.clip(i - (xw < xp[i]) + (xw >= xp[i + 1]), 0, n - 1)
        w = (xw - xp[i]) / (xp[i + 1] - xp[i])
        return fp[i] + w * (fp[i + 1] - fp[i])

    def knots_deg(self) -> np.ndarray:
        """Knots in degrees (for files and plots)."""
        return np.rad2deg(np.asarray(self.knots))

    def mirrored(self, *, odd: bool = False) -> Table:
        """The table of ``f(-x)`` (or ``-f(-x)`` when ``odd``), for the starboard twin.

        Appendix 2: K_m,SS(delta) = K_m,PS(-delta), k_Hv,SS(beta) = k_Hv,PS(-beta), ... Pure jnp, so it
        traces under ``jit`` and ``grad``: the negated knots in reverse order are increasing and span
        less than a period (a table need not start at -pi).
        """
        values = jnp.asarray(self.values)[::-1]
        return Table(knots=-jnp.asarray(self.knots)[::-1], values=-values if odd else values, uniform=self.uniform)


def _is_uniform(knots) -> bool:
    """Equally spaced knots covering the whole period (the closing knot included)."""
    if _is_traced(knots):
        return False
    k = np.asarray(knots, dtype=float)
    if k.ndim != 1 or k.size < 2:
        return False
    gaps = np.diff(np.concatenate([k, [k[0] + TWO_PI]]))
    return bool(np.allclose(gaps, TWO_PI / k.size, rtol=0, atol=1e-9))


def _is_traced(x) -> bool:
    import jax

    return isinstance(x, jax.core.Tracer)
