"""The effect library of the discrepancy workflow: each effect of the model as one registered object.

An :class:`Effect` names a physical effect of the paper, the section it comes from, and the
parameter *directions* it adds to the plain model: columns in the space of the calibration's
parameter vector (the knot values of every table, eta and delta0; :func:`rudderjax.sensitivity.parameters`).
At zero along its directions the model is exactly the model without the effect. The plain (base)
model moves along :func:`base_directions` only: one constant K_m, one constant zeta, one constant k_H
shared by k_Hv and k_Hr, eta = D_P/b, delta0 = 0, no uplift, open-water c_P only, the longitudinal
and lateral sets tied. The start values are the plain model's (:func:`rudderjax.calibration.start_coefficients`
with ``"null"``), so every table starts constant and a direction's null is its zero.

Kinds of direction:

* *shape* (``contrasts``): the knot values of a table minus their mean (m - 1 directions); the
  level stays with the base's constant. K_m(delta), zeta(eps*).
* *table* (``knots``): every knot value on its own: the table's null is a fixed value (uplift 1,
  torque tables 0), or it comes apart from a shared constant (k_Hr), or every knot but an anchor
  (k_Hv(beta) with k_Hv(0) = the shared k_H).
* *scalar*: eta, delta0.

Adding an effect is one :func:`register` call here with a function that returns its directions.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import numpy as np

from .tables import Table

__all__ = ["Effect", "EFFECTS", "Shapes", "register", "base_directions", "effect_directions", "effect_names", "with_effect"]

_SETS = ("longitudinal", "lateral")


@dataclasses.dataclass(frozen=True)
class Effect:
    """One effect of the model.

    Attributes:
        name: stable name (used in reports and ``--base``).
        section: the paper's section or equation.
        description: what it is, in a hydrodynamicist's words.
        where: where in the four quadrants it acts (for the report).
        build: ``build(index, separate) -> list of (parameter index array, weight array)``: its
            directions; ``index(group)`` gives the parameter indices of a coefficient (e.g.
            "lateral.K_m") in knot order; ``separate``: whether the longitudinal and lateral sets are
            apart (``separate_xy`` active).
        example: ``example(c, amplitude, shapes) -> Coefficients``: ``c`` (a plain set) with the
            effect present at a nominal (or, with a seeded :class:`Shapes`, random) shape times
            ``amplitude`` (1 = the nominal size); used to hide the effect in synthetic campaigns and
            to measure detection limits.
    """

    name: str
    section: str
    description: str
    where: str
    build: object
    example: object = None


EFFECTS: dict = {}


def register(name, section, description, where, example):
    """Decorator: register the direction builder of an effect under ``name`` with its ``example``."""

    def deco(build):
        EFFECTS[name] = Effect(name=name, section=section, description=description, where=where, build=build, example=example)
        return build

    return deco


_GRID = np.arange(-180.0, 180.0, 15.0)


def _table(f):
    """A table on a 15 deg grid from f(angle in rad)."""
    return Table.from_degrees(_GRID, [float(f(np.deg2rad(k))) for k in _GRID])


def _both(field):
    return lambda c: (getattr(c.longitudinal, field), getattr(c.lateral, field))


def _set_both(c, field, value):
    return eqx.tree_at(_both(field), c, (value, value))


def with_effect(c, name: str, amplitude: float = 1.0, *, seed: int | None = None):
    """``c`` with effect ``name`` present: its nominal example shape times ``amplitude``, or, with
    ``seed``, a random shape of the same kind and size (:class:`Shapes`)."""
    if name not in EFFECTS:
        raise ValueError(f"unknown effect {name!r}; the library has {list(EFFECTS)}")
    return EFFECTS[name].example(c, float(amplitude), Shapes(seed))


class Shapes:
    """The shapes of the examples: the nominal ones (``seed=None``) or random ones of the same size.

    A random shape is a harmonic series r(x) = sum_{k=1,2} a_k cos kx + b_k sin kx (a, b standard
    normal), scaled to the nominal shape's largest |value| on a 15 deg grid; ``positive`` squares it
    first, ``anchor`` subtracts its value there (so that the shape vanishes at the anchor). A random
    scalar factor is +-(0.7..1.3) with a random sign.
    """

    def __init__(self, seed=None):
        self.rng = None if seed is None else np.random.default_rng(seed)

    def __call__(self, nominal, *, positive=False, anchor=None):
        if self.rng is None:
            return nominal
        a, b = self.rng.standard_normal(2), self.rng.standard_normal(2)

        def r(x):
            return sum(a[k] * np.cos((k + 1) * x) + b[k] * np.sin((k + 1) * x) for k in range(2))

        def raw(x):
            y = r(x) - (r(anchor) if anchor is not None else 0.0)
            return y * y if positive else y

        grid = np.deg2rad(_GRID)
        scale = max(abs(float(nominal(x))) for x in grid) / max(max(abs(float(raw(x))) for x in grid), 1e-12)
        return lambda x: scale * raw(x)

    def scalar(self):
        if self.rng is None:
            return 1.0
        return float(self.rng.choice([-1.0, 1.0]) * self.rng.uniform(0.7, 1.3))

    def bump(self):
        """(start, peak, end) in deg of the uplift bump: the default's, or a random one inside (-30, 0)."""
        if self.rng is None:
            return -25.0, -12.5, 0.0
        peak = float(self.rng.uniform(-20.0, -5.0))
        lo = max(peak - float(self.rng.uniform(5.0, 10.0)), -30.0)
        return lo, peak, min(peak + float(self.rng.uniform(5.0, 10.0)), 0.0)


def _ex_km(c, A, S):
    K0 = float(np.mean(np.asarray(c.lateral.K_m.values)))
    f = S(lambda d: np.cos(2 * d))
    return _set_both(c, "K_m", _table(lambda d: K0 * (1 + 0.25 * A * f(d))))


def _ex_sep(c, A, S):
    K0 = float(np.mean(np.asarray(c.longitudinal.K_m.values)))
    eta = float(np.asarray(c.longitudinal.eta))
    return eqx.tree_at(
        lambda x: (x.longitudinal.K_m, x.longitudinal.eta),
        c,
        (Table.constant(K0 * (1 + 0.25 * A * S.scalar())), np.asarray(eta * (1 - 0.1 * A * abs(S.scalar())))),
    )


def _ex_wake(c, A, S):
    z0 = float(np.mean(np.asarray(c.lateral.zeta.values)))
    # nominal: largest at |eps*| = 45 and 135 deg, where the propeller is loaded and the thrust fixes w_T
    f = S(lambda e: np.sin(2 * e))
    return _set_both(c, "zeta", _table(lambda e: z0 * (1 + 0.3 * A * f(e))))


def _ex_eta(c, A, S):
    return _set_both(c, "eta", np.asarray(float(np.asarray(c.lateral.eta)) * (1 - 0.15 * A * abs(S.scalar()))))


def _ex_delta0(c, A, S):
    return _set_both(c, "delta0", np.asarray(np.deg2rad(2.0 * A * S.scalar())))


def _ex_kHv(c, A, S):
    k0 = float(np.mean(np.asarray(c.lateral.k_Hv.values)))
    f = S(lambda b: np.sin(b) ** 2, positive=True, anchor=0.0)
    return _set_both(c, "k_Hv", _table(lambda b: k0 * (1 + A * f(b))))


def _ex_kHr(c, A, S):
    k0 = float(np.mean(np.asarray(c.lateral.k_Hr.values)))
    f = S(lambda g: np.sin(g) ** 2, positive=True)
    return _set_both(c, "k_Hr", _table(lambda g: k0 * (1 + 0.5 * A + A * f(g))))


def _ex_uplift(c, A, S):
    # nominal: the shape of the default (docs/data.md), a bump over -25 deg < eps* < 0 peaking at 1 + 0.5 A at -12.5 deg
    lo, peak, hi = S.bump()
    k = sorted({-180.0, lo, peak, hi, 0.0})
    return _set_both(c, "uplift", Table.from_degrees(k, [1 + 0.5 * A if x == peak else 1.0 for x in k]))


def _ex_cp(c, A, S):
    f = S(lambda e: 1.0, positive=True)
    return eqx.tree_at(
        lambda x: x.torque.c_P_eps, c, _table(lambda e: -0.15 * A * f(e) * np.cos(e) ** 2 if abs(e) <= np.pi / 2 else 0.0)
    )


def _ex_fq_by(c, A, S):
    fb, fg = S(np.sin), S(np.sin)
    return eqx.tree_at(
        lambda x: (x.torque.F_Q_beta, x.torque.F_Q_gamma),
        c,
        (_table(lambda b: 0.1 * A * fb(b)), _table(lambda g: 0.1 * A * fg(g))),
    )


def _ex_fq_prop(c, A, S):
    fa, fe = S(lambda a: np.cos(a) ** 2), S(np.cos)
    return eqx.tree_at(
        lambda x: (x.torque.c_P_alpha, x.torque.F_Q_eps),
        c,
        (_table(lambda a: -0.1 * A * fa(a)), _table(lambda e: 0.02 * A * fe(e))),
    )


def _ex_swirl(c, A, S):
    # nominal: swirl = 0.1 A, about the forward force at delta = 0 of the HMRI KVLCC2 runs (a fraction of a
    # newton on a model rudder behind a loaded propeller); a random size is 0.7-1.3 times it, positive
    return eqx.tree_at(lambda x: x.swirl, c, np.asarray(0.1 * A * abs(S.scalar())))


def _ex_suction(c, A, S):
    # nominal: s = 0.5 A (half the leading-edge suction lost); a random size is 0.7-1.3 times it
    return eqx.tree_at(lambda x: x.suction_loss, c, np.asarray(min(0.5 * A * abs(S.scalar()), 1.0)))


def effect_names() -> list:
    return list(EFFECTS)


def _sets(separate):
    return [_SETS] if not separate else [("longitudinal",), ("lateral",)]


def _tied(index, field, separate):
    """Per set group (tied: both sets together): the index arrays of ``field`` in each set."""
    return [[index(f"{s}.{field}") for s in group] for group in _sets(separate)]


def _knots(index, field, separate, keep=None):
    out = []
    for group in _tied(index, field, separate):
        for j in range(group[0].size):
            if keep is None or keep(j):
                out.append((np.concatenate([g[j : j + 1] for g in group]), np.ones(len(group))))
    return out


def _contrasts(index, field, separate):
    out = []
    for group in _tied(index, field, separate):
        m = group[0].size
        for j in range(m - 1):
            w = -np.full(m, 1.0 / m)
            w[j] += 1.0
            out.append((np.concatenate(group), np.tile(w, len(group))))
    return out


def _scalar(index, field, sets):
    idx = np.concatenate([index(f"{s}.{field}") for s in sets])
    return [(idx, np.ones(idx.size))]


def base_directions(index, *, separate=False, w_T_knots=()):
    """The plain model's directions: constant K_m, zeta, one k_H (k_Hv and k_Hr together), the two
    sets tied (``separate_xy`` adds the longitudinal-only directions on top of these), and the w_T
    knots (indices into the w_T table) that the measured thrust does not fix, each on its own."""
    out = []
    for field in ("K_m", "zeta"):
        idx = np.concatenate([index(f"{s}.{field}") for s in _SETS])
        out.append((idx, np.ones(idx.size)))
    idx = np.concatenate([index(f"{s}.{f}") for s in _SETS for f in ("k_Hv", "k_Hr")])
    out.append((idx, np.ones(idx.size)))
    wi = index("w_T")
    out += [(wi[j : j + 1], np.ones(1)) for j in w_T_knots]
    return out


@register(
    "km_rudder_angle",
    "4.2-4.3, Fig. 5",
    "jet contraction K_m depends on the rudder angle",
    "all quadrants with propeller action, over delta",
    example=_ex_km,
)
def _km(index, separate):
    return _contrasts(index, "K_m", separate)


@register(
    "separate_xy",
    "4.2, Table 2",
    "separate K_m, eta and delta0 for the longitudinal and the lateral force",
    "F_X against F_Y, everywhere",
    example=_ex_sep,
)
def _sep(index, separate):
    idx = index("longitudinal.K_m")
    return [(idx, np.ones(idx.size)), *_scalar(index, "eta", ("longitudinal",)), *_scalar(index, "delta0", ("longitudinal",))]


@register(
    "wake_loading",
    "4.19",
    "wake ratio zeta (w_R) depends on the propeller loading eps*",
    "over eps*, where the ship speed term matters",
    example=_ex_wake,
)
def _wake(index, separate):
    return _contrasts(index, "zeta", False)


@register(
    "eta_free",
    "4.21",
    "share of the rudder in the propeller jet eta fitted instead of D_P/b",
    "where the jet dominates (near bollard pull)",
    example=_ex_eta,
)
def _eta(index, separate):
    return _scalar(index, "eta", _SETS if not separate else ("lateral",))


@register(
    "neutral_angle",
    "2.3-2.4",
    "neutral rudder angle delta0 differs from 0",
    "small rudder angles, lateral force",
    example=_ex_delta0,
)
def _delta0(index, separate):
    return _scalar(index, "delta0", _SETS if not separate else ("lateral",))


@register(
    "straightening_drift",
    "4.22",
    "flow straightening k_Hv depends on the drift angle beta",
    "drift tests, over beta",
    example=_ex_kHv,
)
def _kHv(index, separate):
    # every k_Hv knot but beta = 0 on its own: k_Hv(0) stays the shared k_H that k_Hr also keeps
    knots = index.knots_deg("lateral.k_Hv")
    return _knots(index, "k_Hv", False, keep=lambda j: abs(knots[j]) > 1e-9)


@register(
    "straightening_yaw",
    "4.22",
    "flow straightening for yaw k_Hr separate from k_Hv and dependent on the yaw angle gamma",
    "yaw tests, over gamma",
    example=_ex_kHr,
)
def _kHr(index, separate):
    return _knots(index, "k_Hr", False)


@register(
    "vortex_ring_uplift",
    "4.4.2-4.4.3, Fig. 13",
    "vortex-ring uplift of K_m in quadrant 4",
    "quadrant 4 (u < 0, n > 0), -90 deg < eps* < 0",
    example=_ex_uplift,
)
def _uplift(index, separate):
    # knots strictly inside quadrant 4: uplift(0) = 1 keeps u_R continuous, and at -90 deg (n = 0) there is no jet
    knots = index.knots_deg("lateral.uplift")
    return _knots(index, "uplift", False, keep=lambda j: -90.0 < knots[j] < 0.0)


@register(
    "cp_loading",
    "5.1-5.3, Fig. 16",
    "centre of pressure shifts with the propeller loading c_P(eps*)",
    "torque, over eps*",
    example=_ex_cp,
)
def _cp(index, separate):
    return [(index("torque.c_P_eps")[j : j + 1], np.ones(1)) for j in range(index("torque.c_P_eps").size)]


def _every_value(index, coefficients):
    """One direction per value of each of the ``coefficients`` (a torque table's knots, each alone)."""
    return [(index(c)[j : j + 1], np.ones(1)) for c in coefficients for j in range(index(c).size)]


@register(
    "torque_drift_yaw",
    "5.3",
    "torque terms in drift F_Q(beta) and yaw F_Q(gamma)",
    "torque in drift and yaw tests",
    example=_ex_fq_by,
)
def _fq_by(index, separate):
    return _every_value(index, ("torque.F_Q_beta", "torque.F_Q_gamma"))


@register(
    "torque_propulsion",
    "5.12",
    "centre of pressure over the inflow angle c_P(alpha) and a propulsion torque rho n^2 D_P^5 F_Q(eps*)",
    "torque, over alpha and eps*",
    example=_ex_fq_prop,
)
def _fq_prop(index, separate):
    return _every_value(index, ("torque.c_P_alpha", "torque.F_Q_eps"))


@register(
    "jet_swirl",
    "beyond the paper (docs/model.md, 'Jet swirl')",
    "forward force of the propeller slipstream's swirl on the rudder, swirl x 1/2 rho A_R q_jet",
    "F_X behind a working propeller, largest at delta = 0 relative to the drag",
    example=_ex_swirl,
)
def _swirl(index, separate):
    return _scalar_of(index, "swirl")


@register(
    "suction_loss",
    "beyond the paper (docs/model.md, 'Suction loss')",
    "the rudder develops only part of the open-water leading-edge suction: C_L (1 - s sin^2 alpha), "
    "C_D + s C_L sin alpha cos alpha",
    "F_X (or the tangential force F_T) at large rudder angles, the normal force unchanged",
    example=_ex_suction,
)
def _suction(index, separate):
    return _scalar_of(index, "suction_loss")


def _scalar_of(index, coefficient):
    idx = index(coefficient)
    return [(idx, np.ones(idx.size))]


def effect_directions(name, index, *, separate=False):
    """The directions of effect ``name`` as (parameter indices, weights) pairs; a written term's name
    (:func:`rudderjax.written_terms.term_effect`) is the one direction of its amplitude."""
    if name.startswith("term.") and name in index.groups:
        return _scalar_of(index, name)
    if name not in EFFECTS:
        raise ValueError(f"unknown effect {name!r}; the library has {list(EFFECTS)}")
    return EFFECTS[name].build(index, separate)
