"""Tabulated coefficient functions of an angle: knots + values, periodic over 360 degrees.

Every coefficient function of the paper (K_m(delta), zeta(eps*), w_T(eps*), k_Hv(beta),
k_Hr(gamma), the quadrant-4 uplift(eps*), c_P(eps*), F_Q(beta), F_Q(gamma), F_Q(eps*)) and the
open-water C_L, C_D, c_P(alpha) is a :class:`Table`. Its ``values`` are an array leaf of the pytree,
so ``jax.grad`` of a loss reaches every tabulated value; its ``knots`` are configuration (a static
field, like a table's knot count), fixed when the table is made: a calibration fits values at
chosen knots, it does not move the knots. A table with other knots is another table (and compiles
anew under ``jit``).

Interpolation is piecewise linear and periodic: the last knot connects to the first one shifted by
2 pi. A table with one knot is a constant (the null value of a coefficient). Knots are radians
inside; :meth:`Table.from_degrees` converts at the edge.

No lookup searches: small tables are sums of hinges, large ones are indexed arithmetically (see
:func:`evaluate_tables`).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np

__all__ = ["Table", "evaluate_tables"]

TWO_PI = 2.0 * np.pi


class Table(eqx.Module):
    """A periodic, piecewise-linear function of an angle.

    Attributes:
        values: function values at the knots (array leaf: what ``jax.grad`` reaches).
        knots: strictly increasing angles [rad] spanning less than one period (static; the first
            knot plus 2 pi is implied as the closing knot).
        shift: None, or a scalar added to every looked-up value: the table of ``values + shift``.
            Internal to the calibration's probe Jacobian, which differentiates with respect to it
            (the derivative along a shift of the whole table, without carrying a tangent through
            the interpolation) inside its compiled pass; every table made elsewhere has none. A
            coefficient file folds a shift into the values; mirroring keeps it (negated for an odd table).
    """

    values: jnp.ndarray
    knots: tuple = eqx.field(static=True)
    shift: object = None

    def __init__(self, knots, values, shift=None):
        k = np.asarray(knots, dtype=float).ravel()
        if k.size < 1:
            raise ValueError("Table knots must be a non-empty 1-D array")
        if k.size > 1 and not np.all(np.diff(k) > 0):
            raise ValueError("Table knots must be strictly increasing")
        if k.size > 1 and k[-1] - k[0] >= TWO_PI - 1e-12:
            raise ValueError("Table knots span a full period; drop the duplicated end knot (periodic tables close on themselves)")
        # Knots are kept in [-pi, pi) (the values rotated with them), so every table starts in the
        # range of arctan2 and the 'principal' fast path is valid for all of them.
        wrapped = np.mod(k + np.pi, TWO_PI) - np.pi
        order = np.argsort(wrapped, kind="stable")
        if not np.array_equal(order, np.arange(k.size)):
            values = np.asarray(values)[order] if isinstance(values, (np.ndarray, list, tuple)) else jnp.asarray(values)[order]
        knots_sorted = wrapped[order]
        if knots_sorted.size > 1 and (
            np.min(np.diff(knots_sorted)) <= 1e-12 or knots_sorted[0] + TWO_PI - knots_sorted[-1] <= 1e-12
        ):
            raise ValueError("Table knots coincide (modulo 360 deg)")
        self.knots = tuple(float(x) for x in knots_sorted)
        self.values = values
        if shift is not None and jnp.ndim(shift) != 0:
            raise ValueError(f"Table shift must be a scalar, got shape {jnp.shape(shift)}")
        self.shift = shift

    def __check_init__(self):
        shape = getattr(self.values, "shape", None)
        if shape is not None and len(shape) == 1 and shape[0] != len(self.knots):
            raise ValueError(f"Table has {len(self.knots)} knots but {shape[0]} values")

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

    def __call__(self, x, *, principal: bool = False, xp=jnp):
        """Evaluate at angles ``x`` [rad] (any shape, any real value).

        ``principal=True`` promises that ``x`` lies in [-pi, pi] (as an arctan2 does), which saves the
        wrap into the table's period (a static hint; the result is the same). ``xp`` is ``jax.numpy``
        (default) or ``numpy``: with NumPy the same function is evaluated without JAX, for tables built
        from other tables when a file is read (no small eager JAX programs; concrete values only).
        """
        if xp is np:
            return _interpolate_numpy(self, x)
        return evaluate_tables((self,), x, principal=principal)[0]

    def knots_deg(self) -> np.ndarray:
        """Knots in degrees (for files and plots)."""
        return np.rad2deg(np.asarray(self.knots))

    def mirrored(self, *, odd: bool = False) -> Table:
        """The table of ``f(-x)`` (or ``-f(-x)`` when ``odd``), for the starboard twin.

        Appendix 2: K_m,SS(delta) = K_m,PS(-delta), k_Hv,SS(beta) = k_Hv,PS(-beta), ... The values are
        reversed with jnp, so this traces under ``jit`` and ``grad``; the negated knots in reverse
        order are increasing and span less than a period (a table need not start at -pi).
        """
        values = jnp.asarray(self.values)[::-1]
        shift = None if self.shift is None else (-self.shift if odd else self.shift)
        return Table(knots=-np.asarray(self.knots)[::-1], values=-values if odd else values, shift=shift)


HINGE_MAX = 12  # tables with at most this many knots are evaluated as a sum of hinges


def evaluate_tables(tables, x, *, principal: bool = False):
    """Evaluate tables that share their knots at the same angles ``x`` [rad], with one lookup.

    Three code paths, chosen statically, give the same piecewise-linear periodic function:

    * one knot: a constant;
    * few knots (<= ``HINGE_MAX``): f(x) = f_0 + s_0 (x - k_0) + sum_j (s_j - s_{j-1}) max(x - k_j, 0),
      no gather and no search, and a reverse mode made of reductions (no scatter); the comparison
      with each knot is exact, also in float32;
    * many knots: the segment from arithmetic on equally spaced knots, or from buckets no wider than
      the smallest gap for irregular ones (shared by all tables), then a gather of each table's value
      and increment.

    Args:
        tables: tables with identical knots.
        x: angles [rad].
        principal: ``x`` is known to lie in [-pi, pi] (static hint that saves the wrap).

    Returns:
        A tuple with one array per table (each table's ``shift`` added, where it has one).
    """
    knots = tables[0].knots
    if any(t.knots != knots for t in tables[1:]):
        raise ValueError("evaluate_tables needs tables with the same knots")
    out = _interpolate(tables, x, principal)
    return tuple(o if t.shift is None else o + t.shift for o, t in zip(out, tables))


def _interpolate(tables, x, principal):
    """The piecewise-linear periodic interpolation of :func:`evaluate_tables` (shifts not added)."""
    knots = tables[0].knots
    x = jnp.asarray(x)
    values = jnp.stack([jnp.asarray(t.values) for t in tables])  # (m, n)
    dtype = jnp.result_type(values, x)
    n = len(knots)
    if n == 1:
        return tuple(jnp.broadcast_to(values[j, 0], x.shape).astype(dtype) for j in range(len(tables)))
    k0 = knots[0]
    if principal and k0 <= -np.pi + 1e-12:
        xw = x  # [-pi, pi] lies in [k0, k0 + 2 pi] (x = pi is k0 + 2 pi, the closing knot, when k0 = -pi)
    elif principal:
        xw = jnp.where(x < k0, x + TWO_PI, x)  # k0 in (-pi, pi): one shift brings [-pi, k0) into the period
    else:
        xw = x - TWO_PI * jnp.floor((x - k0) / TWO_PI)  # exactly x when x is inside the period
    closed = np.concatenate([np.asarray(knots), [k0 + TWO_PI]])
    fp = jnp.concatenate([values, values[:, :1]], axis=1)  # (m, n + 1)
    if n <= HINGE_MAX:
        slopes = (fp[:, 1:] - fp[:, :-1]) / jnp.asarray(np.diff(closed), dtype=values.dtype)  # (m, n)
        out = [fp[j, 0] + slopes[j, 0] * (xw - k0) for j in range(len(tables))]
        for i in range(1, n):
            hinge = jnp.maximum(xw - knots[i], 0.0)
            out = [o + (slopes[j, i] - slopes[j, i - 1]) * hinge for j, o in enumerate(out)]
        return tuple(o.astype(dtype) for o in out)
    uniform = np.allclose(np.diff(closed), TWO_PI / n, rtol=0, atol=1e-12)
    if uniform:
        i = jnp.clip(((xw - k0) * (n / TWO_PI)).astype(jnp.int32), 0, n - 1)
        w = (xw - k0) * (n / TWO_PI) - i
    else:
        xp, width, segment = _lookup(knots)
        b = jnp.clip(((xw - k0) / width).astype(jnp.int32), 0, segment.size - 1)
        i = jnp.asarray(segment)[b]
        xpj = jnp.asarray(xp, dtype=xw.dtype)
        i = jnp.clip(i + (xw >= xpj[i + 1]), 0, n - 1)  # a bucket holds at most one knot
        w = (xw - xpj[i]) / (xpj[i + 1] - xpj[i])
    # one 1-D gather per table and array (value, increment): XLA's gather loop is scalar, and
    # gathering single numbers is 2-3x faster here than gathering (value, increment) rows
    base, step = fp[:, :-1], fp[:, 1:] - fp[:, :-1]
    picked = [jnp.take(base[j], i, mode="clip") + w * jnp.take(step[j], i, mode="clip") for j in range(len(tables))]
    return tuple(p.astype(dtype) for p in picked)


def _interpolate_numpy(table: Table, x) -> np.ndarray:
    """:meth:`Table.__call__` in NumPy: the same periodic piecewise-linear function (``shift`` added), float64."""
    values = np.asarray(table.values, dtype=float)
    x = np.asarray(x, dtype=float)
    if values.size == 1:
        out = np.full(x.shape, values[0])
    else:
        out = np.interp(x, np.asarray(table.knots), values, period=TWO_PI)
    return out if table.shift is None else out + np.asarray(table.shift, dtype=float)


@functools.lru_cache(maxsize=256)
def _lookup(knots: tuple):
    """(closed knot array, bucket width, segment index of each bucket start), cached per knot set (bounded:
    the knot sets of a session are few, and one that falls out is recomputed in microseconds)."""
    k = np.asarray(knots)
    xp = np.concatenate([k, [k[0] + TWO_PI]])
    width = float(np.min(np.diff(xp)))
    count = int(np.ceil(TWO_PI / width - 1e-9))
    width = TWO_PI / count
    starts = k[0] + width * np.arange(count)
    segment = np.clip(np.searchsorted(xp, starts, side="right") - 1, 0, k.size - 1).astype(np.int32)
    return xp, width, segment
