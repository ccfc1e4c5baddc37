"""Model growth: from the plain model, add effects only where cross-validated evidence supports them.

The default fit (schedule "growth"). A user's campaign is often small (29 runs at one propeller rate)
and reaches only part of the four quadrants: fitting every table value (the "graduated" schedule,
~400 values) to it overfits. Instead, at one ukc:

1. **The plain model**: one constant K_m, one constant zeta, one k_H shared by k_Hv and k_Hr, the
   longitudinal and lateral sets tied, eta = D_P/b, delta0 = 0, no uplift, no torque terms, no
   swirl; every w_T knot fitted, those the measured thrust identifies starting at its values with the
   thrust's information on them as prior rows (:func:`wake_from_thrust`, :func:`thrust_prior`; the
   discovery holds them at the thrust's values instead, ``thrust="hold"``). These are the directions of
   :func:`rudderjax.effects.base_directions`.
2. **Candidates**: the effects of :data:`rudderjax.effects.EFFECTS` (each a block of parameter
   directions with a null that is the model without it) whose force components are measured and
   whose tables the torque model reads.
3. **Forward selection by K-fold cross-validation** by test, stratified by test type
   (:func:`fold_ids`). Per step the candidates are ranked by a score test at the current fit
   (:func:`score_tests`, one Jacobian; it depends on the current model only through the space its
   directions span). The leading ones are fitted in every fold, :data:`CONFIRM_BATCH` at a time in score
   order, until the one with the lowest cross-validated error so far passes; *leading* is the first
   ``confirm_top``, every one whose score reaches :data:`SIGNIFICANT_SCORE`, and every one *locked out*:
   a candidate whose gradient vanishes at the current fit (the jet swirl where the fit put the
   longitudinal eta at 0) has no degrees of freedom in the score test but is cross-validated all the
   same (its fits also start from the plain model's null). An addition passes if it lowers the error by
   at least ``min_gain`` (relative) and consistently over the tests: the signed-rank normal score of the
   per-test differences of held-out error (:func:`paired_z`) at least :data:`MIN_Z` (the
   one-standard-error rule); if it raises no measured component's error beyond that component's noise
   floor (:meth:`Selection.traded`: no component traded for another); and if its fit has no value a
   ship cannot have that the current model did not (:func:`rudderjax.parameters.unphysical`: an eta at
   0, a zeta outside [0.2, 5], a w_T of 0.9 or more, a negative swirl, a suction loss outside [0, 1]).
   Where none does, the pairs of the ``confirm_top`` leading candidates are tried: effects that explain
   a disagreement together, neither enough alone, a pair counting only if it also beats each of its
   effects alone (refused ones included) by ``min_gain`` (on the
   HMRI KVLCC2 runs the jet swirl and separate sets together explain the forward force).
   The error is the mean over the measured components of the held-out sum of squared residuals
   over the sum of squares about the mean (1 - cross-validated R^2). Under the torque model "combined"
   (the default, ``torque_model="auto"``), the torque terms of (5.3) and (5.12) are candidates like the
   effects: the chosen model names its torque model (:func:`rudderjax.calibration.schedule.torque_model_of`).
4. **Backward elimination**, once forward selection stops: an added effect that no longer earns
   ``min_gain`` after later additions is removed.
5. **Smoothness by cross-validation**: when the chosen model has a table effect, its smoothness weight
   is chosen from ``smoothness x SMOOTHNESS_FACTORS`` by the same error.
6. **The final fit** on all samples; :func:`rudderjax.fit_ukc` then refits it from further starts
   until two agree and gives the standard errors of
   :data:`rudderjax.calibration.uncertainty.DEFAULT_ESTIMATOR` in the chosen directions.

Every fit is Levenberg-Marquardt along the model's directions, the samples padded to one length so that
every fold shares one compilation. A model's fit on all samples is the better of a graduated fit
(smoothness x100, x10, x1) from the plain model's null and a fit from the nearest model fitted before;
its fold fits start from it (warm starts), and the fits of selection stop at a relative improvement
of :data:`rudderjax.calibration.grower.SELECTION_TOL` per iteration (docs/performance.md, "Model growth": the measured saving).
"""

from __future__ import annotations

import dataclasses
import functools

import jax.numpy as jnp
import numpy as np

from ..campaign import Campaign
from ..effects import EFFECTS, effect_directions
from .crossval import CVSummary, paired_z
from .grower import Grower, graduated_fit
from .problem import Problem
from .schedule import torque_tables_used
from .solver import levenberg_marquardt

__all__ = [
    "CONFIRM_BATCH",
    "MIN_Z",
    "SIGNIFICANT_SCORE",
    "GrownModel",
    "Round",
    "Selection",
    "Step",
    "Trial",
    "grow",
    "SMOOTHNESS_FACTORS",
]

MIN_Z = 1.0
"""The signed-rank score (:func:`paired_z`) an addition's gain must reach besides ``min_gain``: the
one-standard-error rule of cross-validation (Hastie, Tibshirani & Friedman, *The Elements of
Statistical Learning*, sec. 7.10) test by test, so that a gain carried by a few tests is not an
addition (measured: docs/validation.md, "Constants")."""
SIGNIFICANT_SCORE = 1.645
"""A candidate whose score test's normal score is at least this (one-sided p < 0.05) is cross-validated
at its step however many lead it (besides the ``confirm_top`` leading ones and those the score test
cannot test)."""
CONFIRM_BATCH = 2
"""Per step the leading candidates are cross-validated this many at a time, in score order, until the
best so far passes (the same additions as all of them at a fraction of the cost: docs/validation.md,
"Constants")."""
SMOOTHNESS_FACTORS = (1.0, 10.0, 100.0)
"""Multipliers of the smoothness weight tried by cross-validation when the model has a table effect."""
# the coefficients whose tables or values each effect moves, to tell which components it reaches
_TORQUE_EFFECTS = {
    "cp_loading": ("c_P_eps",),
    "torque_drift_yaw": ("F_Q_beta", "F_Q_gamma"),
    "torque_propulsion": ("c_P_alpha", "F_Q_eps"),
}


@dataclasses.dataclass(frozen=True)
class Step:
    """One forward ("add") or backward ("remove") step of the growth: the effect (a pair joined by "+")
    and the cross-validated error before and after it."""

    action: str
    effect: str
    cv_before: float
    cv_after: float


@dataclasses.dataclass(frozen=True)
class Trial:
    """A model cross-validated at the last forward round and not added: its effect (a pair joined by
    "+") and the cross-validated error before and with it."""

    effect: str
    cv_before: float
    cv_after: float


@dataclasses.dataclass(frozen=True)
class Round:
    """One forward round of the growth.

    Attributes:
        active: the effects in the model at its start; current: that model's :class:`CVSummary`.
        scores: every remaining candidate's score test at that model's fit (:func:`score_tests`).
        tried: the models cross-validated, by the tuple of effects added, with their :class:`CVSummary`.
        added: the effects added (a tuple of one or two), None at the last round.
        refused: the tried models whose fit has values no ship has that the round's model had not
            (:meth:`Grower.unphysical`), not added whatever their error: {effects: {name: why}}.
        locked_out: the candidates the score test could not test at the round's fit but could at the
            plain model's (cross-validated all the same: :meth:`Grower.ranked`).
    """

    active: tuple
    scores: dict
    current: CVSummary
    tried: dict
    added: tuple | None
    refused: dict = dataclasses.field(default_factory=dict)
    locked_out: tuple = ()


@dataclasses.dataclass(frozen=True)
class Selection:
    """The rule an addition must pass (module docstring, step 3).

    Attributes:
        min_gain: the relative drop of the cross-validated error an effect must bring (and keep, to stay).
        min_z: the signed-rank score (:func:`paired_z`) the gain must also reach (:data:`MIN_Z`; 0 or less:
            the gain alone).
        min_excess_share: None, or the share of the current model's error above its noise floor an addition
            must also close (the discovery's rule for naming an effect).
        guard: whether an addition must also leave every measured component's cross-validated error
            within its noise floor (:attr:`CVSummary.floors`) of the current model's: a gain in one
            component may not be bought with a loss in another.
    """

    min_gain: float = 0.05
    min_z: float = MIN_Z
    min_excess_share: float | None = None
    guard: bool = True

    def traded(self, best: CVSummary, current: CVSummary) -> list:
        """The components whose cross-validated error ``best`` raises by more than the current model's
        noise floor of that component (none without the ``guard``)."""
        if not self.guard:
            return []
        return [k for k in current.r2 if k in best.r2 and current.r2[k] - best.r2[k] > current.floors.get(k, 0.0)]

    def passes(self, tried: dict, current: CVSummary, key: tuple | None = None) -> bool:
        """Whether the tried model ``key`` (default: the one of lowest error) lowers the cross-validated
        error by at least ``min_gain`` (relative) with a test-by-test signed-rank score of at least
        ``min_z``; a pair must also lower it by ``min_gain`` below each of its effects alone, where those
        were tried (both are needed); with ``min_excess_share``, close that share of the current model's
        error above its noise floor; with the ``guard``, trade no component (:meth:`traded`)."""
        if not tried:
            return False
        key = min(tried, key=lambda c: tried[c].error) if key is None else key
        best = tried[key]
        if best.error > (1 - self.min_gain) * current.error:
            return False
        if any(best.error > (1 - self.min_gain) * tried[(c,)].error for c in key if len(key) > 1 and (c,) in tried):
            return False
        if self.min_excess_share is not None:
            if current.error - best.error < self.min_excess_share * (current.error - current.floor):
                return False
        if self.traded(best, current):
            return False
        return self.min_z <= 0 or paired_z(current, best) >= self.min_z

    def chosen(self, tried: dict, current: CVSummary, exclude=()) -> tuple | None:
        """The model of lowest cross-validated error among the ``tried`` ones that pass, or None; those in
        ``exclude`` are not chosen but still count as the singles a pair must beat."""
        passing = [key for key in tried if key not in exclude and self.passes(tried, current, key)]
        return min(passing, key=lambda c: tried[c].error) if passing else None


@dataclasses.dataclass(frozen=True)
class GrownModel:
    """The model chosen by :func:`grow` and its final fit.

    Attributes:
        final: the effects added to the plain model, in order.
        steps: the forward and backward :class:`Step` records, in order.
        rejected: the :class:`Trial` records of the last forward round (candidates tried and not added).
        cv_error: cross-validated error of the final model; cv_r2: per measured component, 1 - its error.
        cv_base: the plain model's :class:`CVSummary` (base effects included).
        smoothness: the smoothness weight chosen; folds: the number of folds.
        z, P: the final fit (unconstrained parameters) and its directions; fitted_values: the rank of
            the data Jacobian along P (the values the data fix).
        loss: the final loss; problem: the :class:`Problem`; w_T_free: w_T knots fitted with the forces (all:
            those the thrust identifies with the thrust's information as prior rows).
        history: the forward :class:`Round` records.
        cv_final: the final model's :class:`CVSummary`; grower: the :class:`Grower` (its cached fits and
            cross-validation of any model on the same samples).
        at_bounds: the final fit's values no ship has ({name: why}, :meth:`Grower.unphysical`; empty
            when all are physical).
        locked_out: the candidates some round's score test could not test (cross-validated all the same).
        unreached: the candidates no measured sample reaches (the score test has no degrees of freedom at
            the plain model's fit either: a drift effect in a campaign without drift); never tried.
        refused: the models not added for values no ship has, {effects joined by "+": {name: why}}.
        traded: the models not added because they raise another component's error beyond its noise
            floor, {effects joined by "+": [components]} (:meth:`Selection.traded`).
    """

    final: list
    steps: tuple
    rejected: tuple
    cv_error: float
    cv_r2: dict
    cv_base: CVSummary
    smoothness: float
    folds: int
    z: np.ndarray
    P: np.ndarray
    fitted_values: int
    loss: float
    problem: Problem = dataclasses.field(repr=False)
    w_T_free: np.ndarray = dataclasses.field(repr=False)
    history: tuple = dataclasses.field(default=(), repr=False)
    cv_final: CVSummary | None = dataclasses.field(default=None, repr=False)
    grower: Grower | None = dataclasses.field(default=None, repr=False)
    at_bounds: dict = dataclasses.field(default_factory=dict)
    locked_out: tuple = ()
    refused: dict = dataclasses.field(default_factory=dict)
    traded: dict = dataclasses.field(default_factory=dict)
    unreached: tuple = ()


def _candidates(campaign, torque_model, candidates):
    """The effects worth trying: their components measured and their tables read by the torque model."""
    has_torque = campaign.F_Q is not None and np.isfinite(campaign.F_Q).any()
    used = {t.split(".")[1] for t in torque_tables_used(torque_model)}
    out = []
    for name in candidates or EFFECTS:
        tables = _TORQUE_EFFECTS.get(name)
        if tables is not None and (not has_torque or not set(tables) <= used):
            continue
        out.append(name)
    return out


def grow(
    ship,
    campaign: Campaign,
    layout,
    *,
    ukc_mask,
    torque_model: str = "5.3",
    smoothness: float = 0.01,
    candidates=None,
    base=(),
    folds: int = 5,
    seed: int = 0,
    selection: Selection | None = None,
    confirm_top: int = 4,
    confirm_batch: int | None = CONFIRM_BATCH,
    max_steps: int | None = None,
    max_iter: int = 40,
    thrust: str = "prior",
    progress=None,
) -> GrownModel:
    """Grow the model at one ukc (module docstring) on the samples ``ukc_mask`` of the campaign.

    Args:
        layout: the plain model on the fit's knot layout (:func:`start_coefficients` with "null").
        candidates: the effects to try (default: the library); base: effects always in the model.
        selection: the rule an addition must pass (:class:`Selection`; default ``Selection()``).
        confirm_top: per step, how many of the leading candidates (by the score test) may be cross-validated.
        confirm_batch: they are cross-validated in score order this many at a time, until the best so far
            passes (:data:`CONFIRM_BATCH`; None: all ``confirm_top`` at every step, as discovery does to
            see which candidates explain the same).
        max_steps: the most forward steps (None: until no candidate earns ``selection.min_gain``).
        thrust: where T_P is measured, the w_T knots the thrust identifies get its information as prior
            rows ("prior", the calibration's) or are held at its values ("hold", the discovery's: a model
            that lacks an effect cannot then bend w_T away from the thrust to hide it).
    """
    rule = Selection() if selection is None else selection
    say = progress or (lambda m: None)
    options = dict(torque_model=torque_model, smoothness=smoothness, folds=folds, seed=seed, max_iter=max_iter, thrust=thrust)
    g = Grower(ship, campaign, ukc_mask, layout, **options)
    pool = [c for c in _candidates(g.sub, torque_model, candidates) if c not in base]
    start = g.cv(list(base))
    say(f"{'base ' + '+'.join(base) if base else 'plain model'}: cross-validated error {start.error:.4g}")
    rounds = len(pool) if max_steps is None else max_steps
    active, current, steps, history = _forward(g, pool, list(base), start, rule, rounds, confirm_top, confirm_batch, say)
    last = next((h.added for h in reversed(history) if h.added is not None), ())  # the last addition
    if len(active) > len(last) + len(base):
        active, current = _backward(g, active, current, steps, rule.min_gain, say, keep=(*last, *base))
    smooth, current = _smoothness(g, active, current)
    P = g.directions(active)
    z, loss, rank = _final_fit(g, active, P, smooth)
    final_round = history[-1] if history else None
    rejected = () if final_round is None else _rejected(final_round)
    return GrownModel(
        final=[a for a in active if a not in base],
        steps=tuple(steps),
        rejected=rejected,
        cv_error=current.error,
        cv_r2=current.r2,
        cv_base=start,
        smoothness=smoothness * smooth,
        folds=folds,
        z=z,
        P=P,
        fitted_values=rank,
        loss=loss,
        problem=g.problems[-1],
        w_T_free=g.w_T_free,
        history=tuple(history),
        cv_final=current,
        grower=g,
        at_bounds=g.unphysical(active, smooth),
        locked_out=tuple(dict.fromkeys(c for h in history for c in h.locked_out)),
        refused={"+".join(k): v for h in history for k, v in h.refused.items()},
        traded=_traded(history, rule),
        unreached=tuple(c for c, sc in history[-1].scores.items() if sc["df"] == 0 and not sc.get("locked_out"))
        if history
        else (),
    )


def _traded(history, rule) -> dict:
    """The models tried that would have passed but for the rule's guard: {effects joined by "+": components}."""
    unguarded = dataclasses.replace(rule, guard=False)
    out = {}
    for h in history:
        for key, r in h.tried.items():
            if (t := rule.traded(r, h.current)) and unguarded.passes(h.tried, h.current, key):
                out["+".join(key)] = t
    return out


def _final_fit(g, active, P, smooth):
    """The final fit of the chosen model on all samples (to 1e-10): (z, loss, the rank of the data Jacobian
    along its directions P)."""
    z, _ = g.full(active, smooth)
    z, loss = graduated_fit(g.problems[-1], z, P, g.all.args, solve=levenberg_marquardt, max_iter=g.max_iter, steps=(smooth,))
    JP = g.problems[-1].jacobian(jnp.asarray(z), *g.all.args(smooth))[: 3 * g.all.pts.shape[1]] @ P
    rank = int(np.linalg.matrix_rank(JP, tol=1e-9 * max(float(np.abs(JP).max()), 1e-300) * max(JP.shape))) if JP.size else 0
    return z, loss, rank


def _rejected(last: Round) -> tuple:
    """The :class:`Trial` records of a forward round: the models it cross-validated and did not add."""
    return tuple(Trial("+".join(c), last.current.error, r.error) for c, r in last.tried.items() if c != last.added)


def _forward(g, pool, active, current, rule, rounds, confirm_top, confirm_batch, say):
    """Forward selection (module docstring, step 3): (active, current, steps, history)."""
    steps, history = [], []
    for _ in range(rounds):
        remaining = [c for c in pool if c not in active]
        order, scores = g.ranked(active, remaining) if remaining else ([], {})
        leading = _leading(order, scores, confirm_top)
        tried, best, batch = {}, None, max(confirm_batch or len(leading), 1)
        refused, known = {}, set(g.unphysical(active))
        choose = functools.partial(_choose, g, rule, active, current, tried, refused, known)

        for k in range(0, len(leading), batch):  # in score order, a batch at a time
            tried |= {(c,): g.cv([*active, c]) for c in leading[k : k + batch]}
            best = choose()
            if best is not None:
                break
        if best is None:  # effects that act together: a pair of the leading candidates, neither enough alone
            alone = leading[:confirm_top]
            tried |= {(a, b): g.cv([*active, a, b]) for i, a in enumerate(alone) for b in alone[i + 1 :]}
            best = choose()
        locked = tuple(c for c in leading if scores[c].get("locked_out"))
        history.append(
            Round(
                active=tuple(active), scores=scores, current=current, tried=tried, added=best, refused=refused, locked_out=locked
            )
        )
        if best is None:
            break
        steps.append(Step("add", "+".join(best), current.error, tried[best].error))
        say(f"  added {' and '.join(best)}: cross-validated error {current.error:.4g} -> {tried[best].error:.4g}")
        active = active + list(best)
        current = tried[best]
    return active, current, steps, history


def _choose(g, rule, active, current, tried, refused, known):
    """The best passing model of ``tried`` (``rule.chosen``) among those whose fit has no value a ship
    cannot have beyond the ``known`` ones of the current model; the others enter ``refused`` (in place).
    A refused single still counts as the effect a pair with it must beat: a partner that only keeps the
    single's values physical, without lowering the error, is not named."""
    for key in [k for k in tried if k not in refused and rule.passes(tried, current, k)]:
        new = {n: why for n, why in g.unphysical([*active, *key]).items() if n not in known}
        if new:
            refused[key] = new
    return rule.chosen(tried, current, exclude=refused)


def _leading(order, scores, confirm_top):
    """The candidates a round cross-validates, in score order: the ``confirm_top`` leading ones, every one
    with a score of at least :data:`SIGNIFICANT_SCORE`, and every one locked out (:meth:`Grower.ranked`)."""
    return [
        c for i, c in enumerate(order) if i < confirm_top or scores[c].get("locked_out") or scores[c]["z"] >= SIGNIFICANT_SCORE
    ]


def _backward(g, active, current, steps, min_gain, say, *, keep):
    """Remove every effect (but those just added, ``keep``) whose removal costs less than ``min_gain``."""
    for name in [a for a in active if a not in keep]:
        without = g.cv([a for a in active if a != name])
        if without.error <= current.error / (1 - min_gain):
            steps.append(Step("remove", name, current.error, without.error))
            say(f"  removed {name}: cross-validated error {current.error:.4g} -> {without.error:.4g}")
            active = [a for a in active if a != name]
            current = without
    return active, current


def _smoothness(g, active, current):
    """The smoothness multiplier with the lowest cross-validated error, when a table effect is active."""
    if not any(g.index.is_table(g.index.parameters[int(i)].coefficient) for e in active for i, _ in _pairs(g, e)):
        return 1.0, current
    trials = {1.0: current} | {f: g.cv(active, f) for f in SMOOTHNESS_FACTORS if f != 1.0}
    best = min(trials, key=lambda f: trials[f].error)
    return best, trials[best]


def _pairs(g, name):
    return [(idx[0], w) for idx, w in effect_directions(name, g.index, separate="separate_xy" in [name])]
