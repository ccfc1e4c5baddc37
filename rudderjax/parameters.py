"""The parameters of a coefficient set: every value that a fit, a sensitivity study or an effect moves.

A coefficient set (:class:`rudderjax.Coefficients`) holds tables (K_m(delta), zeta(eps*), w_T(eps*),
...) and two scalars per force direction (eta, delta0). Its *parameters* are the tables' values at
their knots and the scalars, in a fixed order (:func:`parameters`). Each is described by a
:class:`Parameter`: which coefficient (``"lateral.K_m"``, ``"w_T"``, ``"torque.c_P_eps"``,
``"longitudinal.eta"``) and, for a table value, its knot angle in radians, as data. A
:class:`ParameterIndex` is the ordered collection, with the indices of each coefficient, the
constraint of each parameter and the smoothness rows of each table; names such as
``"lateral.K_m@+15deg"`` are for display only and are never parsed back.

Constraints are a reparameterisation (as dynamax's ``parameters.py``): the optimiser moves an
unconstrained z, the model sees theta = :func:`constrain` (z):

    K_m, eta in (0, 1)      theta = sigmoid(z)
    zeta, k_Hv, k_Hr,
    uplift > 0              theta = softplus(z)  (uplift: a multiplier on K_m, sec. 4.4.3)
    w_T < 1                 theta = 1 - softplus(z)
    others                  theta = z

Clients: calibration, discovery (its effects are directions in this parameter space), sensitivity.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .coefficients import Coefficients, InflowCoefficients, TorqueCoefficients
from .tables import Table

__all__ = [
    "Parameter",
    "ParameterIndex",
    "parameters",
    "with_parameters",
    "refine_tables",
    "relayout",
    "coefficient_of",
    "BEYOND_PAPER",
    "at_range_edge",
    "constrain",
    "unconstrain",
    "identifiable",
    "unphysical",
    "IDENTIFIABLE_FRACTION",
    "IDENTIFIABLE_FLOOR",
    "FREE",
    "UNIT_INTERVAL",
    "POSITIVE",
    "BELOW_ONE",
]

SCALARS = ("eta", "delta0")
FREE, UNIT_INTERVAL, POSITIVE, BELOW_ONE = 0, 1, 2, 3
_UNIT_INTERVAL = ("K_m", "eta")
_POSITIVE = ("zeta", "k_Hv", "k_Hr", "uplift")
IDENTIFIABLE_FRACTION = 0.05
"""A value is identifiable when its standard error is below this fraction of max(|value|, :data:`IDENTIFIABLE_FLOOR`)."""
IDENTIFIABLE_FLOOR = 0.05
"""The magnitude below which a value's standard error is judged against this floor instead (values near 0)."""


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter of a coefficient set.

    Attributes:
        coefficient: the coefficient it belongs to, as ``set.field`` (``"lateral.K_m"``,
            ``"torque.F_Q_beta"``), ``"w_T"``, ``"swirl"`` or ``"suction_loss"``.
        knot: the knot angle [rad] of a table value; None for a scalar (eta, delta0).
    """

    coefficient: str
    knot: float | None = None

    @property
    def field(self) -> str:
        """The coefficient's field name (``"K_m"``, ``"w_T"``, ``"eta"``)."""
        return self.coefficient.split(".")[-1]

    @property
    def knot_deg(self) -> float | None:
        return None if self.knot is None else float(np.rad2deg(self.knot))

    @property
    def name(self) -> str:
        """Display name: ``"lateral.K_m@+15deg"`` for a knot value, the coefficient for a scalar."""
        return self.coefficient if self.knot is None else f"{self.coefficient}@{self.knot_deg:+g}deg"

    @property
    def constraint(self) -> int:
        """FREE, UNIT_INTERVAL, POSITIVE or BELOW_ONE (see the module docstring)."""
        f = self.field
        return UNIT_INTERVAL if f in _UNIT_INTERVAL else POSITIVE if f in _POSITIVE else BELOW_ONE if f == "w_T" else FREE


class ParameterIndex:
    """The ordered parameters of a coefficient set (as :func:`parameters` flattens it).

    ``index("lateral.K_m")`` gives the indices of a coefficient's parameters, in knot order.
    """

    def __init__(self, params):
        self.parameters = tuple(params)
        groups: dict = {}
        for i, p in enumerate(self.parameters):
            groups.setdefault(p.coefficient, []).append(i)
        self.groups = {k: np.asarray(v) for k, v in groups.items()}

    def __len__(self) -> int:
        return len(self.parameters)

    @property
    def n(self) -> int:
        return len(self.parameters)

    def __call__(self, coefficient: str) -> np.ndarray:
        return self.groups[coefficient]

    def __eq__(self, other) -> bool:
        return isinstance(other, ParameterIndex) and self.parameters == other.parameters

    def __hash__(self) -> int:
        return hash(self.parameters)

    @property
    def names(self) -> list:
        """Display names, one per parameter."""
        return [p.name for p in self.parameters]

    def knots(self, coefficient: str) -> np.ndarray:
        """Knot angles [rad] of a table coefficient's parameters (empty for a scalar)."""
        return np.asarray([p.knot for p in self.parameters if p.coefficient == coefficient and p.knot is not None])

    def knots_deg(self, coefficient: str) -> np.ndarray:
        return np.rad2deg(self.knots(coefficient))

    def is_table(self, coefficient: str) -> bool:
        return self.parameters[self.groups[coefficient][0]].knot is not None

    def constraints(self) -> np.ndarray:
        """Per parameter: FREE, UNIT_INTERVAL, POSITIVE or BELOW_ONE."""
        return np.asarray([p.constraint for p in self.parameters], int)

    def matches(self, patterns) -> np.ndarray:
        """Per parameter: whether its coefficient matches any of the glob ``patterns`` (``"*.K_m"``, ``"torque.*"``)."""
        return np.asarray([any(fnmatch.fnmatchcase(p.coefficient, pat) for pat in patterns) for p in self.parameters], bool)

    def smoothness_rows(self) -> np.ndarray:
        """Index triples (i-1, i, i+1) of neighbouring knots within each periodic table of >= 3 knots."""
        rows = []
        for c, idx in self.groups.items():
            m = len(idx)
            if self.is_table(c) and m >= 3:
                rows += [(idx[(j - 1) % m], idx[j], idx[(j + 1) % m]) for j in range(m)]
        return np.asarray(rows, int).reshape(-1, 3)


def _paths(c: Coefficients):
    """(coefficient, getter) of every parameter array: table values and the scalars eta, delta0."""
    out = [("w_T", lambda x: x.w_T.values)]
    for direction in ("longitudinal", "lateral"):
        for f in dataclasses.fields(InflowCoefficients):
            if f.name in SCALARS:
                out.append((f"{direction}.{f.name}", lambda x, d=direction, n=f.name: getattr(getattr(x, d), n)))
            else:
                out.append((f"{direction}.{f.name}", lambda x, d=direction, n=f.name: getattr(getattr(x, d), n).values))
    for f in dataclasses.fields(TorqueCoefficients):
        out.append((f"torque.{f.name}", lambda x, n=f.name: getattr(x.torque, n).values))
    out.append(("swirl", lambda x: x.swirl))
    out.append(("suction_loss", lambda x: x.suction_loss))
    if c.terms is not None:  # the written terms' amplitudes, "term.F_X += drag x sign delta", ...
        out += [(f"term.{t.name}", lambda x, i=i: x.terms.amplitudes[i]) for i, t in enumerate(c.terms.specs)]
    return out


BEYOND_PAPER = ("swirl", "suction_loss")
"""The scalar coefficients beyond the paper's model (the jet swirl, the open-water suction loss): null 0,
added by the growth where cross-validation supports them, held at their start value by the full-table
schedules."""


def coefficient_of(c: Coefficients, coefficient: str):
    """The table or scalar ``coefficient`` (``"lateral.K_m"``, ``"w_T"``, ``"term.F_X += drag x sign delta"``:
    a written term's amplitude) of the set ``c``."""
    if coefficient.startswith("term."):
        return c.terms.amplitude(coefficient[len("term.") :])
    return functools.reduce(getattr, coefficient.split("."), c)


def parameters(c: Coefficients):
    """The parameters of ``c``.

    Returns:
        (theta, index, rebuild): the flat vector of values, its :class:`ParameterIndex`, and a function
        of a vector returning ``c`` with those values (``rebuild(theta)`` is ``c``).
    """
    paths = _paths(c)
    values = [jnp.asarray(get(c)) for _, get in paths]
    flat, unravel = ravel_pytree(values)
    params = []
    for (name, _get), v in zip(paths, values):
        table = coefficient_of(c, name)
        if isinstance(table, Table):
            params.extend(Parameter(name, float(k)) for k in table.knots)
        else:
            params.append(Parameter(name))
        assert v.size == (len(table.knots) if isinstance(table, Table) else 1)
    return flat, ParameterIndex(params), lambda theta: with_parameters(c, unravel(theta))


def with_parameters(c: Coefficients, values) -> Coefficients:
    """``c`` with the parameter arrays (in the order of :func:`parameters`, one array per coefficient) replaced."""
    getters = [get for _, get in _paths(c)]
    return eqx.tree_at(lambda x: [g(x) for g in getters], c, list(values))


def refine_tables(c: Coefficients, knot_step_deg: float = 15.0) -> Coefficients:
    """The same model with every table's knots refined to include a uniform grid every ``knot_step_deg``.

    The refined table interpolates the same piecewise-linear function, so the model is unchanged; each
    knot becomes local, so that a constant (null) table can take a shape.
    """
    grid = np.deg2rad(np.arange(-180.0, 180.0, knot_step_deg))

    def refine(t):
        if not isinstance(t, Table):
            return t
        k = np.union1d(np.asarray(t.knots), grid)
        k = k[np.concatenate([[True], np.diff(k) > 1e-9])]  # merge knots that coincide up to rounding
        return Table(knots=k, values=np.asarray(t(k)))

    return jax.tree_util.tree_map(refine, c, is_leaf=lambda x: isinstance(x, Table))


def relayout(layout: Coefficients, source: Coefficients) -> Coefficients:
    """``layout``'s knots with ``source``'s values (each source table evaluated at the layout's knots)."""
    values = []
    for name, get in _paths(layout):
        t = coefficient_of(layout, name)
        if isinstance(t, Table):
            values.append(jnp.asarray(coefficient_of(source, name)(jnp.asarray(t.knots))))
        elif name.startswith("term.") and (source.terms is None or source.terms.amplitude(name[5:]) is None):
            values.append(jnp.asarray(get(layout)))  # a term the source does not have keeps the layout's amplitude
        elif name.startswith("term."):
            values.append(jnp.asarray(source.terms.amplitude(name[5:])))
        else:
            values.append(jnp.asarray(get(source)))
    return with_parameters(layout, values)


def constrain(z, kind):
    """theta from the unconstrained z, per parameter of constraint ``kind`` (module docstring)."""
    return jnp.where(
        kind == UNIT_INTERVAL,
        jax.nn.sigmoid(z),
        jnp.where(kind == POSITIVE, jax.nn.softplus(z), jnp.where(kind == BELOW_ONE, 1.0 - jax.nn.softplus(z), z)),
    )


def unconstrain(theta, kind) -> np.ndarray:
    """The inverse of :func:`constrain` (NumPy); values on or past a bound are moved 1e-9 inside it."""
    t = np.asarray(theta, float)
    eps = 1e-9
    sig = np.log(np.clip(t, eps, 1 - eps) / (1 - np.clip(t, eps, 1 - eps)))
    sp = np.log(np.expm1(np.clip(t, eps, None)))
    sp3 = np.log(np.expm1(np.clip(1.0 - t, eps, None)))
    return np.where(kind == UNIT_INTERVAL, sig, np.where(kind == POSITIVE, sp, np.where(kind == BELOW_ONE, sp3, t)))


def identifiable(stderr, theta) -> np.ndarray:
    """Per value: its standard error is below 5 % of max(|value|, 0.05) (:data:`IDENTIFIABLE_FRACTION`,
    :data:`IDENTIFIABLE_FLOOR`); an infinite or NaN standard error is not. The one rule of the
    calibration's report, the thrust's w_T knots and the planner."""
    floor = np.maximum(np.abs(np.asarray(theta, float)), IDENTIFIABLE_FLOOR)
    return np.asarray(stderr, float) < IDENTIFIABLE_FRACTION * floor


_SLIPSTREAM = {"longitudinal": "F_X sees no slipstream", "lateral": "F_Y and F_Q see no slipstream"}

_EDGES = {
    ("eta", 1): "the whole rudder in the slipstream (eta trades with K_m: the slipstream's share of the span "
    "against its strength)",
    ("K_m", 1): "no contraction of the slipstream",
    ("K_m", 0): "the slipstream adds nothing",
}


def at_range_edge(index: ParameterIndex, theta, moved=None, tol: float = 1e-6) -> dict:
    """The values of ``theta`` at an edge of their parametrisation's range, among the parameters ``moved``
    (default all), per coefficient: {coefficient: why}: a value in (0, 1) (eta, K_m) within ``tol`` of 0 or
    1, a positive one (zeta, k_Hv, k_Hr) within ``tol`` of 0, w_T within ``tol`` of 1. The data pushed the
    value as far as its range lets it go; the figures that rest on it deserve a second look. (eta at 0 is
    also a value no ship has: :func:`unphysical`.)"""
    theta = np.asarray(theta, float)
    moved = np.ones(theta.size, bool) if moved is None else np.asarray(moved, bool)
    out: dict = {}
    for p, x, m in zip(index.parameters, theta, moved):
        kind = p.constraint
        top = kind in (UNIT_INTERVAL, BELOW_ONE) and x >= 1.0 - tol
        bottom = kind in (UNIT_INTERVAL, POSITIVE) and x <= tol
        if m and (top or bottom) and p.coefficient not in out:
            edge = 1 if top else 0
            why = _EDGES.get((p.field, edge), f"at the {'top' if top else 'bottom'} of its range")
            where = "" if p.knot is None else f" at {p.knot_deg:+g} deg"
            out[p.coefficient] = f"{p.coefficient} = {x:.3g}{where}: {why}"
    return out


def unphysical(index: ParameterIndex, theta, moved=None) -> dict:
    """The values of ``theta`` no ship has, among the parameters ``moved`` (bool; default all), per
    coefficient: {coefficient: why}. A share of the rudder in the jet eta below 0.01 (the force
    component sees no slipstream, and every effect that acts through the jet has a zero gradient there),
    a wake ratio zeta outside [0.2, 5], a wake fraction w_T of 0.9 or more, a negative jet swirl, a
    suction loss outside [0, 1], an uplift below 0.05."""
    theta = np.asarray(theta, float)
    moved = np.ones(theta.size, bool) if moved is None else np.asarray(moved, bool)
    rules = {
        "eta": (lambda x: x < 0.01, None),
        "zeta": (lambda x: not 0.2 <= x <= 5.0, "the rudder's wake that many times the propeller's (zeta outside [0.2, 5])"),
        "w_T": (lambda x: x >= 0.9, "a wake fraction no ship has (w_T >= 0.9: next to no inflow to the propeller)"),
        "swirl": (lambda x: x < 0.0, "< 0: the slipstream's swirl would push the rudder aft"),
        "suction_loss": (lambda x: not 0.0 <= x <= 1.0, "a share of the leading-edge suction outside [0, 1]"),
        "uplift": (lambda x: x < 0.05, "K_m all but vanishes in quadrant 4"),
    }
    bad: dict = {}
    for p, x, m in zip(index.parameters, theta, moved):
        rule = rules.get(p.field)
        if m and rule is not None and rule[0](x):
            bad.setdefault(p.coefficient, []).append((p, x))
    out = {}
    for coefficient, items in bad.items():
        field = coefficient.split(".")[-1]
        worst = max(items, key=lambda t: abs(t[1] - 1.0) if field == "zeta" else (abs(t[1] - 0.2) if field == "w_T" else -t[1]))
        p, x = worst
        where = "" if p.knot is None else f" at {p.knot_deg:+g} deg" + (f" ({len(items)} knots)" if len(items) > 1 else "")
        why = _SLIPSTREAM.get(coefficient.split(".")[0], "no slipstream") if field == "eta" else rules[field][1]
        out[coefficient] = f"{coefficient} = {x:.3g}{where}: {why}"
    return out
