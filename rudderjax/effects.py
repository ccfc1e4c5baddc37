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
  level stays with the base's constant. K_m(delta), zeta(eps*), k_Hv(beta).
* *table* (``knots``): every knot value on its own: the table's null is a fixed value (uplift 1,
  torque tables 0) or it comes apart from a shared constant (k_Hr).
* *scalar*: eta, delta0.

Adding an effect is one :func:`register` call here with a function that returns its directions.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["Effect", "EFFECTS", "register", "base_directions", "effect_directions", "effect_names"]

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
    """

    name: str
    section: str
    description: str
    where: str
    build: object


EFFECTS: dict = {}


def register(name, section, description, where):
    """Decorator: register the direction builder of an effect under ``name``."""

    def deco(build):
        EFFECTS[name] = Effect(name=name, section=section, description=description, where=where, build=build)
        return build

    return deco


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
    """The plain model's directions: constant K_m, zeta, one k_H (k_Hv and k_Hr together), tied sets,
    and the w_T knots (indices into the w_T table) that the measured thrust does not fix, each on its own."""
    out = []
    for group in _sets(separate):
        for field in ("K_m", "zeta"):
            idx = np.concatenate([index(f"{s}.{field}") for s in group])
            out.append((idx, np.ones(idx.size)))
        idx = np.concatenate([index(f"{s}.{f}") for s in group for f in ("k_Hv", "k_Hr")])
        out.append((idx, np.ones(idx.size)))
    wi = index("w_T")
    out += [(wi[j : j + 1], np.ones(1)) for j in w_T_knots]
    return out


@register(
    "km_rudder_angle",
    "4.2-4.3, Fig. 5",
    "jet contraction K_m depends on the rudder angle",
    "all quadrants with propeller action, over delta",
)
def _km(index, separate):
    return _contrasts(index, "K_m", separate)


@register(
    "separate_xy",
    "4.2, Table 2",
    "separate K_m, eta and delta0 for the longitudinal and the lateral force",
    "F_X against F_Y, everywhere",
)
def _sep(index, separate):
    idx = index("longitudinal.K_m")
    return [(idx, np.ones(idx.size)), *_scalar(index, "eta", ("longitudinal",)), *_scalar(index, "delta0", ("longitudinal",))]


@register(
    "wake_loading",
    "4.19",
    "wake ratio zeta (w_R) depends on the propeller loading eps*",
    "over eps*, where the ship speed term matters",
)
def _wake(index, separate):
    return _contrasts(index, "zeta", False)


@register(
    "eta_free",
    "4.21",
    "share of the rudder in the propeller jet eta fitted instead of D_P/b",
    "where the jet dominates (near bollard pull)",
)
def _eta(index, separate):
    return _scalar(index, "eta", _SETS if not separate else ("lateral",))


@register("neutral_angle", "2.3-2.4", "neutral rudder angle delta0 differs from 0", "small rudder angles, lateral force")
def _delta0(index, separate):
    return _scalar(index, "delta0", _SETS if not separate else ("lateral",))


@register("straightening_drift", "4.22", "flow straightening k_Hv depends on the drift angle beta", "drift tests, over beta")
def _kHv(index, separate):
    return _contrasts(index, "k_Hv", False)


@register(
    "straightening_yaw",
    "4.22",
    "flow straightening for yaw k_Hr separate from k_Hv and dependent on the yaw angle gamma",
    "yaw tests, over gamma",
)
def _kHr(index, separate):
    return _knots(index, "k_Hr", False)


@register(
    "vortex_ring_uplift",
    "4.4.2-4.4.3, Fig. 13",
    "vortex-ring uplift of K_m in quadrant 4",
    "quadrant 4 (u < 0, n > 0), -90 deg < eps* < 0",
)
def _uplift(index, separate):
    # knots strictly inside quadrant 4: uplift(0) = 1 keeps u_R continuous, and at -90 deg (n = 0) there is no jet
    knots = index.knots_deg("lateral.uplift")
    return _knots(index, "uplift", False, keep=lambda j: -90.0 < knots[j] < 0.0)


@register("cp_loading", "5.1-5.3, Fig. 16", "centre of pressure shifts with the propeller loading c_P(eps*)", "torque, over eps*")
def _cp(index, separate):
    return [(index("torque.c_P_eps")[j : j + 1], np.ones(1)) for j in range(index("torque.c_P_eps").size)]


@register("torque_drift_yaw", "5.3", "torque terms in drift F_Q(beta) and yaw F_Q(gamma)", "torque in drift and yaw tests")
def _fq_by(index, separate):
    out = []
    for g in ("torque.F_Q_beta", "torque.F_Q_gamma"):
        out += [(index(g)[j : j + 1], np.ones(1)) for j in range(index(g).size)]
    return out


@register(
    "torque_propulsion",
    "5.12",
    "centre of pressure over the inflow angle c_P(alpha) and a propulsion torque rho n^2 D_P^5 F_Q(eps*)",
    "torque, over alpha and eps*",
)
def _fq_prop(index, separate):
    out = []
    for g in ("torque.c_P_alpha", "torque.F_Q_eps"):
        out += [(index(g)[j : j + 1], np.ones(1)) for j in range(index(g).size)]
    return out


def effect_directions(name, index, *, separate=False):
    """The directions of effect ``name`` as (parameter indices, weights) pairs."""
    if name not in EFFECTS:
        raise ValueError(f"unknown effect {name!r}; the library has {list(EFFECTS)}")
    return EFFECTS[name].build(index, separate)
