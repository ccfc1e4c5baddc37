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
   (:func:`score_tests`, one Jacobian), the leading ones are fitted in every fold, :data:`CONFIRM_BATCH`
   at a time in score order up to ``confirm_top``, until the one with the lowest cross-validated error
   so far passes: it is added if it lowers the error by at least
   ``min_gain`` (relative) and consistently over the tests: the signed-rank normal score of the
   per-test differences of held-out error (:func:`paired_z`) at least :data:`MIN_Z` (the
   one-standard-error rule). Where none does, the pairs of the leading candidates are tried: effects
   that explain a disagreement together, neither enough alone, a pair counting only if it also beats
   each of its effects alone by ``min_gain`` (on the HMRI KVLCC2 runs the jet swirl and a free eta
   together explain the forward force).
   The error is the mean over the measured components of the held-out sum of squared residuals
   over the sum of squares about the mean (1 - cross-validated R^2).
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
of :data:`SELECTION_TOL` per iteration (docs/performance.md, "Model growth": the measured saving).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..campaign import Campaign
from ..effects import EFFECTS, base_directions, effect_directions
from ..parameters import parameters
from .arrays import campaign_arrays, component_scales
from .crossval import CVSummary, cv_summary, fold_ids, median_over_tests, paired_z
from .problem import Problem
from .schedule import torque_tables_used
from .score import directions_matrix, score_tests
from .solver import levenberg_marquardt
from .wake import thrust_prior, wake_from_thrust

__all__ = [
    "CONFIRM_BATCH",
    "MIN_Z",
    "GrownModel",
    "Grower",
    "Round",
    "Selection",
    "Step",
    "Trial",
    "grow",
    "graduated_fit",
    "SMOOTHNESS_FACTORS",
    "SELECTION_TOL",
]

_STEPS = (100.0, 10.0, 1.0)  # graduated smoothing of every fit
SELECTION_TOL = 1e-7
"""Relative loss improvement per iteration that stops the fits of model selection (the final fit: 1e-10)."""
MIN_Z = 1.0
"""The signed-rank score (:func:`paired_z`) an addition's gain must reach besides ``min_gain``: the
one-standard-error rule of cross-validation (Hastie, Tibshirani & Friedman, *The Elements of
Statistical Learning*, sec. 7.10) test by test, so that a gain carried by a few tests is not an
addition (measured: docs/validation.md, "Constants")."""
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
    """

    active: tuple
    scores: dict
    current: CVSummary
    tried: dict
    added: tuple | None


@dataclasses.dataclass(frozen=True)
class Selection:
    """The rule an addition must pass (module docstring, step 3).

    Attributes:
        min_gain: the relative drop of the cross-validated error an effect must bring (and keep, to stay).
        min_z: the signed-rank score (:func:`paired_z`) the gain must also reach (:data:`MIN_Z`; 0 or less:
            the gain alone).
        min_excess_share: None, or the share of the current model's error above its noise floor an addition
            must also close (the discovery's rule for naming an effect).
    """

    min_gain: float = 0.05
    min_z: float = MIN_Z
    min_excess_share: float | None = None

    def passes(self, tried: dict, current: CVSummary, key: tuple | None = None) -> bool:
        """Whether the tried model ``key`` (default: the one of lowest error) lowers the cross-validated
        error by at least ``min_gain`` (relative) with a test-by-test signed-rank score of at least
        ``min_z``; a pair must also lower it by ``min_gain`` below each of its effects alone, where those
        were tried (both are needed); with ``min_excess_share``, close that share of the current model's
        error above its noise floor."""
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
        return self.min_z <= 0 or paired_z(current, best) >= self.min_z

    def chosen(self, tried: dict, current: CVSummary) -> tuple | None:
        """The model of lowest cross-validated error among the ``tried`` ones that pass, or None."""
        passing = [key for key in tried if self.passes(tried, current, key)]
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


class _Data:
    """Padded arrays of a subset of the samples (one length for every fold)."""

    def __init__(self, campaign, mask, length, scale):
        self.pts, self.meas, self.w, self.sub = campaign_arrays(campaign, mask, length)
        self.scale = scale
        self.n = int(mask.sum())

    def args(self, factor):
        return tuple(jnp.asarray(a) for a in (self.pts, self.meas, self.w, self.scale, factor))


class Grower:
    """Fits and cross-validation of any model (a list of effects added to the plain model) at one ukc.

    The problem on the plain model's layout, the folds (:func:`fold_ids`), and per model (the set of
    effects and a smoothness multiplier), cached:

    * :meth:`full`: its fit on all samples, the better of two: from the plain model's null with graduated
      smoothing, and from the nearest model already fitted (fewest effects apart; one it contains first:
      the added effects at their null make it that model exactly), projected onto its directions;
    * :meth:`cv`: its cross-validated error (:class:`CVSummary`), the fold fits started from that fit;
    * :meth:`refit`: its residuals after refitting to some components only;
    * :meth:`noise_level`: the noise's share of its residuals;
    * :meth:`ranked`: the score tests of candidate effects at its fit.

    Selection fits stop at a relative improvement of :data:`SELECTION_TOL` per iteration.

    Args:
        ship, campaign: the ship and the campaign; sel: the samples used (one ukc).
        layout: the plain model on the fit's knot layout (:func:`rudderjax.calibration.start_coefficients`, "null").
        torque_model, smoothness, folds, seed, max_iter: as :func:`grow`.
        thrust: where T_P is measured, the w_T knots the thrust identifies get its information as prior
            rows ("prior") or are held at its values ("hold").
    """

    def __init__(self, ship, campaign, sel, layout, *, torque_model, smoothness, folds, seed, max_iter, thrust="prior"):
        if thrust not in ("prior", "hold"):
            raise ValueError(f"thrust must be 'prior' or 'hold', not {thrust!r}")
        self.ship, self.max_iter, self.torque_model = ship, max_iter, torque_model
        sub = campaign.select(sel)
        self.sub, self.folds = sub, folds
        fold = fold_ids(sub, folds, seed)
        self.fold = fold
        scale = component_scales(sub)
        train_len = max(int((fold != k).sum()) for k in range(folds))
        test_len = max(int((fold == k).sum()) for k in range(folds))
        self.train = [_Data(sub, fold != k, train_len, scale) for k in range(folds)]
        self.test = [_Data(sub, fold == k, test_len, scale) for k in range(folds)]
        self.all = _Data(sub, np.ones(len(sub), bool), len(sub), scale)
        theta0, self.index, _ = parameters(layout)
        theta0 = np.array(theta0)
        self.w_T_free, prior = self._wake(theta0, layout, smoothness, thrust)
        self.problems = [
            Problem(ship, layout, torque_model=torque_model, smoothness=smoothness, prior=prior) for _ in range(folds + 1)
        ]
        self.z0 = self.problems[0].inverse(theta0)
        for p, d in zip(self.problems, [*self.train, self.all]):
            p.set_pattern(d.pts, np.ones(self.index.n, bool))
        self.test_index = np.unique(sub.test_id, return_inverse=True)[1]  # per sample, its test's index
        self._fits: dict = {}  # (frozenset of effects, smoothness multiplier) -> (z, loss) on all samples
        self._cv: dict = {}

    def _wake(self, theta0, layout, smoothness, thrust):
        """(the w_T knots fitted with the forces, the problems' prior rows or None). Where the campaign
        has T_P, ``theta0`` takes the thrust fit's values at the knots it identifies (in place); with
        ``thrust="prior"`` every knot is fitted, with the thrust's information on those as prior rows
        (:func:`thrust_prior`), with ``"hold"`` they are held at the thrust's values and the others fitted."""
        index, sub = self.index, self.sub
        every = np.arange(index("w_T").size)
        if sub.T_P is None or not np.isfinite(sub.T_P).any():
            return every, None
        table, info = wake_from_thrust(self.ship, sub, layout.w_T, smoothness=smoothness)
        wi, ok = index("w_T"), info["identified"]
        theta0[wi[ok]] = np.asarray(table.values)[ok]
        if thrust == "hold":
            return np.flatnonzero(~ok), None
        return every, thrust_prior(table, info, wi)

    def directions(self, active) -> np.ndarray:
        """The directions matrix (parameters x directions) of the model with the ``active`` effects."""
        separate = "separate_xy" in active
        pairs = base_directions(self.index, separate=separate, w_T_knots=self.w_T_free)
        for name in active:
            pairs += effect_directions(name, self.index, separate=separate)
        return directions_matrix(pairs, self.index.n)

    def _project(self, z, P):
        """z moved onto the model's directions P through z0 (the least-squares projection)."""
        return self.z0 + P @ np.linalg.lstsq(P, np.asarray(z) - self.z0, rcond=None)[0]

    def _fit_all(self, z, P, steps):
        """A selection fit on all samples from z along P (:func:`graduated_fit` at the smoothness ``steps``)."""
        return graduated_fit(
            self.problems[-1],
            z,
            P,
            self.all.args,
            solve=levenberg_marquardt,
            max_iter=self.max_iter,
            steps=steps,
            tol=SELECTION_TOL,
        )

    def full(self, active, smooth=1.0):
        """(z, loss) of the model with the ``active`` effects on all samples (cached): from the plain
        model's null with graduated smoothing and from the nearest model fitted before, the lower kept
        (a warm start alone can stay at a kink of the model it came from: on the HMRI KVLCC2 runs the
        jet swirl does not move from the plain model's fit)."""
        key = (frozenset(active), smooth)
        if key in self._fits:
            return self._fits[key]
        P = self.directions(active)
        fits = [self._fit_all(self.z0, P, tuple(f * smooth for f in _STEPS))]
        if self._fits:  # the nearest: fewest effects apart, one inside this one first, then the smoothness
            parent = min(self._fits, key=lambda k: (len(k[0] ^ key[0]), not k[0] <= key[0], abs(np.log(k[1] / smooth))))
            fits.append(self._fit_all(self._project(self._fits[parent][0], P), P, (smooth,)))
        self._fits[key] = min(fits, key=lambda f: f[1])
        return self._fits[key]

    def refit(self, active, components):
        """The mean squared (normalised) residual of every component at the model's fit on all samples,
        and after refitting that model to ``components`` only (indices into F_X, F_Y, F_Q; the others'
        weights 0), warm-started from the fit: two arrays of 3 (NaN where a component is not measured).
        :meth:`noise_level` gives the noise's share of the first."""
        P = self.directions(active)
        z_all, _ = self.full(active)
        d, problem = self.all, self.problems[-1]
        w = np.array(d.w, copy=True)
        w[~np.isin(np.arange(w.shape[0]), components)] = 0.0

        def args(f):
            return tuple(jnp.asarray(a) for a in (d.pts, d.meas, w, d.scale, f))

        z, _ = graduated_fit(
            problem, z_all, P, args, solve=levenberg_marquardt, max_iter=self.max_iter, steps=(1.0,), tol=SELECTION_TOL
        )
        n = d.w.sum(axis=1)

        def ms(x):
            ss = np.sum(d.w * (np.asarray(problem.model(x, d.pts)) - d.meas) ** 2, axis=1)
            return np.where(n > 0, ss / np.maximum(n, 1e-300), np.nan)

        return ms(z_all), ms(z)

    def noise_level(self, active):
        """Per component the median over tests of each test's mean squared (normalised) residual at the
        model's fit on all samples (:func:`rudderjax.discovery.unexplained`'s noise level; NaN where not
        measured): a misfit confined to some tests leaves it near the noise's."""
        z_all, _ = self.full(active)
        d, problem = self.all, self.problems[-1]
        r2 = np.asarray(d.w * (np.asarray(problem.model(z_all, d.pts)) - d.meas) ** 2)[:, : d.n]
        ok = np.asarray(d.w)[:, : d.n] > 0
        return np.array([median_over_tests(r2[i], ok[i], self.test_index) if ok[i].any() else np.nan for i in range(len(ok))])

    def cv(self, active, smooth=1.0) -> CVSummary:
        """Cross-validated error of the model with the ``active`` effects (:func:`cv_summary`, cached)."""
        key = (frozenset(active), smooth)
        if key in self._cv:
            return self._cv[key]
        P = self.directions(active)
        z_all, _ = self.full(active, smooth)
        sq = np.zeros((3, len(self.sub)))  # held-out squared residual of every sample, per component
        for k in range(self.folds):
            z, _ = graduated_fit(
                self.problems[k],
                z_all,
                P,
                self.train[k].args,
                solve=levenberg_marquardt,
                max_iter=self.max_iter,
                steps=(smooth,),
                tol=SELECTION_TOL,
            )
            te = self.test[k]
            pred = np.asarray(self.problems[k].model(z, te.pts))
            sq[:, self.fold == k] = (te.w * (pred - te.meas) ** 2)[:, : te.n]
        self._cv[key] = cv_summary(sq, self.all.meas, self.all.w > 0, self.test_index)
        return self._cv[key]

    def ranked(self, active, candidates):
        """(candidates by their score test at the fit of ``active`` on all samples, best first, df > 0
        only; every candidate's score test)."""
        P = self.directions(active)
        problem = self.problems[-1]
        z, _ = self.full(active)
        scores = score_tests(problem, z, P, candidates, self.index, self.all.args(1.0), separate="separate_xy" in active)
        return sorted((c for c in scores if scores[c]["df"] > 0), key=lambda c: -scores[c]["z"]), scores


def graduated_fit(problem, z, P, args_at, *, solve, max_iter, steps=_STEPS, tol=1e-10):
    """Levenberg-Marquardt (``solve``) along P from z with graduated smoothing: the smoothness weight at
    each factor of ``steps`` in turn (default x100, x10, then x1; ``args_at(factor)``: the residual
    arguments at that factor), each run stopped at a relative improvement ``tol``. Returns (z, loss)."""
    loss = float("nan")
    for f in steps:  # every stage to ``tol``: warm-up stages stopped at 1e-3 cost the hidden wake_loading of
        # tests/test_discovery.py a fifth of its held-out gain (gap 0.0171 -> 0.0210, a worse minimum)
        z, loss, _, _ = solve(problem, z, P, args_at(f), max_iter=max_iter, tol=tol)
    return z, loss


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
    )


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
        leading = order[:confirm_top]
        tried, best, batch = {}, None, max(confirm_batch or len(leading), 1)
        for k in range(0, len(leading), batch):  # in score order, a batch at a time
            tried |= {(c,): g.cv([*active, c]) for c in leading[k : k + batch]}
            best = rule.chosen(tried, current)
            if best is not None:
                break
        if best is None:  # effects that act together: a pair of the leading candidates, neither enough alone
            tried |= {(a, b): g.cv([*active, a, b]) for i, a in enumerate(leading) for b in leading[i + 1 :]}
            best = rule.chosen(tried, current)
        history.append(Round(active=tuple(active), scores=scores, current=current, tried=tried, added=best))
        if best is None:
            break
        steps.append(Step("add", "+".join(best), current.error, tried[best].error))
        say(f"  added {' and '.join(best)}: cross-validated error {current.error:.4g} -> {tried[best].error:.4g}")
        active = active + list(best)
        current = tried[best]
    return active, current, steps, history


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
