"""The discrepancy workflow: find where model and measurement disagree, name the missing effect,
add it, refit, and show the gap shrink (the paper's own method, made systematic).

The selection is the calibration's model growth (:func:`rudderjax.calibration.growth.grow`) on the
fitting split, with a significance level; the held-out split (20 % of the tests, stratified by test
type) then measures the gap each addition closes.

1. **The base model** (default: the plain model of :mod:`rudderjax.effects`, plus any ``base``
   effects), fitted by Levenberg-Marquardt with graduated smoothing (x100, x10, x1).
2. **Localise** the disagreement: the normalised residuals (model - measured)/sd of F_X, F_Y, F_Q
   binned by quadrant, test type, eps*, delta, beta and gamma; each bin's share of the residual sum of
   squares (:mod:`rudderjax.discovery.localise`).
3. **Rank** every candidate effect by a score (Lagrange-multiplier) test of its directions at their
   null, from one Jacobian at the current fit (:func:`rudderjax.discovery.score_tests`).
4. **Forward selection by cross-validation** (5 folds of whole tests, stratified by type): the
   ``confirm_top`` leading candidates are each fitted in every fold; of those that pass, the one with
   the lowest cross-validated error is added: it must lower that error by at least ``min_gain`` (5 %) *and*
   consistently over the tests: the signed-rank score of the per-test differences of held-out error
   at least ``min_z`` (the one-standard-error rule, :data:`rudderjax.calibration.growth.MIN_Z`).
   Where no single candidate does, the pairs of the leading ones are tried (effects that explain a
   gap together, neither enough alone; a pair must beat each of its effects alone by ``min_gain``).
   Each addition must also close at least ``min_excess_share`` (half) of the current model's
   cross-validated error above its noise floor (near the floor, a 5 % gain is the folds' noise).
   Then backward elimination of any effect that no longer earns its place.
5. **Joint sufficiency and confirmation.** The effects selected are *named* only if together they
   close at least ``min_excess_share`` (half) of the base model's cross-validated error above the
   noise floor (the median over tests of the held-out mean square): a partial explanation of a
   disagreement that no library effect describes (an effect outside the library) is reported as
   such, with what is left *unexplained* by component and bin, and nothing is named; nor is anything
   named when the base model's error is within :data:`MIN_EXCESS` (25 %) of the floor ("within the
   noise"). Then each
   addition, in order, must shrink the held-out gap (tests outside the whole selection) by
   ``min_gain``; one that does not is reported, not named, and the named effects are refitted
   without it. Where T_P is measured, the selection holds the w_T knots the thrust identifies at its
   values (``thrust="hold"``) and an effect is named only if the same workflow with those knots fitted
   within the thrust's information (``thrust="prior"``), given the effects the selection added (named
   or not) as its only candidates, names it too (:data:`THRUST_PRIOR_REASON` otherwise).
6. **Mimics.** A candidate that, at the step an effect was added, brings at least half its gain in
   cross-validated error and whose held-out errors do not differ significantly from the added one's
   (signed-rank z < 2, :func:`rudderjax.calibration.crossval.paired_z`) is reported with it: "ambiguous
   between A and B" (e.g. k_Hv(beta) and k_Hr(gamma) in a campaign of drift and yaw tests at one
   speed).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from ..calibration import campaign_arrays, component_statistics, heldout_mask, start_coefficients
from ..calibration.crossval import paired_z
from ..calibration.growth import MIN_Z, Selection, grow
from ..campaign import Campaign
from ..effects import EFFECTS
from ..ship import Ship
from .localise import gap, localise, regions, unexplained
from .report import DiscoveryCV, DiscoveryReport, DiscoveryStep, DiscoveryTrial
from .terms import search_terms

__all__ = ["discover"]

UNEXPLAINED_R2 = 0.5
"""Cross-validated R^2 of the final model below which a measured component is reported unexplained as a
whole (with one sample per test the per-bin test against the noise cannot see a misfit every test shares)."""
MIN_EXCESS = 0.25
"""How far above the noise floor the base model's cross-validated error must be for anything to be
named (a fraction of the floor): below it, a gain is a systematic misfit far below the noise
(docs/validation.md, "Constants")."""
AMBIGUOUS_Z = 2.0
"""Paired z (:func:`rudderjax.calibration.crossval.paired_z`) below which two candidates that both pass are
not told apart by the data."""
OWN_SHARE = 0.5
"""Where several components are unexplained, the share of one's mean squared residual that refitting
the final model to it alone must remove for its misfit to count as another component's (collateral)."""


def _step_record(name, scores, current, trial, sub, ship, *, ambiguous, cv_before, cv_after) -> DiscoveryStep:
    """One added effect (or pair, ``name`` joined by "+"): where, its score test, the gaps before and after."""
    parts = name.split("+")
    before = localise(current.pred, sub, ship, top=2)[:2]
    systematic = regions(current.pred, sub, ship)[:1]
    first = scores.get(parts[0], {"statistic": float("nan"), "df": 0, "z": float("nan"), "p_value": float("nan")})
    return DiscoveryStep(
        effect=name,
        description="; ".join(EFFECTS[p].description for p in parts),
        section="; ".join(EFFECTS[p].section for p in parts),
        where="; ".join(f"{EFFECTS[p].description} ({EFFECTS[p].where})" for p in parts)
        + "; largest residual share before: "
        + ", ".join(f"{x['component']} {x['bin']} ({x['share']:.0%})" for x in before)
        + "".join(f"; the model {x['side']} the measured {x['component']} for {x['where']}" for x in systematic),
        statistic=first["statistic"],
        df=first["df"],
        z=first["z"],
        p_value=first["p_value"],
        cv_before=cv_before,
        cv_after=cv_after,
        gap_before=current.gap,
        gap_after=trial.gap,
        ambiguous_with=ambiguous,
        candidates=dict(scores),
    )


def _component_misfits(cv, pred, sub, ship, found) -> list:
    """Components the final model does not explain (cross-validated R^2 below :data:`UNEXPLAINED_R2`),
    each at its largest systematic region (``found``, :func:`regions`) where it has one, else at the bin
    where its residual's mean square is largest (of the bins that are not every sample)."""
    rows = []
    for k, r2 in cv.r2.items():
        if r2 >= UNEXPLAINED_R2:
            continue
        region = next((x for x in found if x["component"] == k), None)
        if region is not None:
            rows.append(
                {
                    "where": f"{k}, {region['where']}",
                    "share": region["share"],
                    "cv_r2": r2,
                    "side": region["side"],
                    "peak": region["peak"],
                }
            )
            continue
        bins = [x for x in localise(pred, sub, ship, top=50) if x["component"] == k]
        part = [x for x in bins if x["share"] < 0.999] or bins
        top = max(part, key=lambda x: x["mean_square"]) if part else {"bin": "everywhere", "share": 1.0, "mean_square": 0.0}
        rows.append({"where": f"{k}, {top['bin']}", "share": top["share"], "cv_r2": r2})
    return rows


def _attribute(grower, active, rows) -> tuple[list, dict]:
    """(the unexplained rows kept, the attribution) where more than one component is unexplained.

    Each is refitted alone (:meth:`rudderjax.calibration.Grower.refit`); a component whose misfit
    that removes by at least :data:`OWN_SHARE` while another's stays is *collateral* (the joint fit traded it
    against the other's, through the coefficients they share) and leaves the unexplained list. Of those
    left ("own"), where more than one, each is also dropped from the fit (the others refitted without it):
    a component whose mean squared residual above its noise level (:meth:`~rudderjax.calibration.Grower.noise_level`)
    dropping another removes by at least :data:`OWN_SHARE`, while dropping it does not remove the other's,
    is collateral to that one (a misfit in F_X that pulls the shared coefficients away from where F_Q at
    large drift needs them, and that F_Q alone cannot pull back). Where every
    component fits alone, all stay: one set of coefficients cannot fit them together."""
    component = lambda r: r["where"].split(",", 1)[0]  # noqa: E731  (rows are "F_Y, delta in [10, 20) deg")
    names = list(grower.sub.row_names)
    flagged = [k for k in names if any(component(r) == k for r in rows)]
    if len(flagged) < 2:
        return rows, {}
    removed, share = {}, lambda before, after: 1.0 - after / before if before > 0 else 0.0  # noqa: E731
    for k in flagged:
        joint, alone = grower.refit(active, [names.index(k)])
        removed[k] = share(joint[names.index(k)], alone[names.index(k)])
    own = [k for k in flagged if removed[k] < OWN_SHARE]
    collateral = [k for k in flagged if k not in own] if own else []
    attribution = {"removed_alone": removed}
    if len(own) > 1:
        without, noise = {}, grower.noise_level(active)
        for k in own:
            joint, rest = grower.refit(active, [names.index(j) for j in names if j != k])
            without[k] = {j: share(joint[i] - noise[i], rest[i] - noise[i]) for j in own if j != k for i in [names.index(j)]}
        follows = [j for j in own if any(without[k][j] >= OWN_SHARE > without[j][k] for k in own if k != j)]
        if len(follows) < len(own):
            collateral += follows
            own = [k for k in own if k not in follows]
        attribution["removed_without"] = without
    kept = [r for r in rows if component(r) not in collateral]
    return kept, {**attribution, "collateral": collateral, "own": own}


def _split(campaign, ukc, heldout_fraction, seed):
    sel = np.isclose(campaign.ukc, ukc)
    held = heldout_mask(campaign, heldout_fraction, seed, by_type=True) & sel  # every kind of test in both splits
    if not held.any() or held.sum() == sel.sum():
        raise ValueError(f"discover needs both fitting and held-out tests at ukc {ukc:g}; heldout_fraction = {heldout_fraction}")
    return sel & ~held, held


THRUST_PRIOR_REASON = "not confirmed with w_T fitted within the thrust's information"


def discover(
    ship: Ship,
    campaign: Campaign,
    *,
    base=(),
    candidates=None,
    ukc: float | None = None,
    heldout_fraction: float = 0.2,
    seed: int = 0,
    min_z: float = MIN_Z,
    max_steps: int | None = None,
    smoothness: float = 0.01,
    max_iter: int = 40,
    confirm_top: int = 4,
    min_gain: float = 0.05,
    min_excess_share: float = 0.5,
    folds: int = 5,
    thrust: str = "hold",
    progress=None,
) -> DiscoveryReport:
    """Run the workflow (module docstring) at one ukc (default: the largest in the campaign).

    Args:
        base: effects already in the base model; candidates: the effects to try (default: the library).
        heldout_fraction, seed: the held-out split, by test and stratified by test type.
        min_z: the signed-rank score an addition's gain must reach over the tests (module docstring).
        max_steps: the most forward steps (None: until none passes); confirm_top: the leading candidates
            (by the score test) cross-validated per step; folds: the cross-validation's folds.
        min_gain: the relative drop of the cross-validated error an addition must bring.
        min_excess_share: the share of the base model's cross-validated error above the noise floor the
            selected effects must close together to be named.
        thrust: where T_P is measured, "hold" (default): the selection holds the w_T knots the thrust
            identifies at its values, and an effect is named only if the same workflow with those knots
            fitted within the thrust's information ("prior", :func:`rudderjax.calibration.wake.thrust_prior`),
            given the effects the selection added (named or not) as its only candidates, names it too;
            "prior": that workflow alone.
        progress: a callable given a line per step (e.g. ``print``).
    """
    ukc = max(float(x) for x in campaign.ukc) if ukc is None else float(ukc)
    say = progress or (lambda m: None)
    for b in base:
        if b not in EFFECTS:
            raise ValueError(f"unknown base effect {b!r}; the library has {list(EFFECTS)}")
    candidates = [c for c in (candidates or EFFECTS) if c not in base]
    fit_mask, held = _split(campaign, ukc, heldout_fraction, seed)
    rule = Selection(min_gain=min_gain, min_z=min_z, min_excess_share=min_excess_share)
    options = dict(smoothness=smoothness, folds=folds, seed=seed, max_steps=max_steps, max_iter=max_iter, thrust=thrust)
    options |= dict(candidates=candidates, base=tuple(base), selection=rule, confirm_top=confirm_top, progress=say)
    # every candidate's cross-validation at every step (confirm_batch None): to see which explain the same
    layout = start_coefficients(ship, "null", ukc=ukc)
    g = grow(ship, campaign, layout, ukc_mask=fit_mask, torque_model="combined", confirm_batch=None, **options)
    held_out = _HeldOut(g.problem, campaign, fit_mask, held)
    cv = _sufficiency(g, min_excess_share)
    steps, partial, named, maps, base_eval = _confirm(g, held_out, base, cv, min_gain, ship, say)
    removed = {s.effect for s in g.steps if s.action == "remove"}
    named = [e for e in named if e not in removed]
    steps = [s for s in steps if all(e not in removed for e in s.effect.split("+"))]
    new = [e for e in named if e not in base]
    unconfirmed = []
    if thrust == "hold" and new and campaign.T_P is not None and np.isfinite(campaign.T_P[fit_mask]).any():
        settings = dict(heldout_fraction=heldout_fraction, seed=seed, min_z=min_z, smoothness=smoothness, max_iter=max_iter)
        settings |= dict(confirm_top=confirm_top, min_gain=min_gain, min_excess_share=min_excess_share, folds=folds)
        unconfirmed = _thrust_check(ship, campaign, g, base, new, ukc, settings)
        if unconfirmed:
            say(f"not named with w_T fitted within the thrust's information: {unconfirmed}")
            named = [e for e in named if e not in unconfirmed]
            for s in [s for s in steps if any(e in unconfirmed for e in s.effect.split("+"))]:
                steps.remove(s)
                partial.append(dataclasses.replace(s, not_named=THRUST_PRIOR_REASON))
    gone = removed | set(unconfirmed)
    maps = [m for m in maps if m[0] == "base" or all(e not in gone for e in m[0].split("+"))]
    return _report(
        g, held_out, ship, ukc=ukc, base=base, named=named, steps=steps, partial=partial, maps=maps, base_eval=base_eval, cv=cv
    )


def _thrust_check(ship, campaign, g, base, new, ukc, settings) -> list:
    """The effects of ``new`` that the same workflow with the thrust-identified w_T knots fitted within the
    thrust's information (``thrust="prior"``) does not name, given the effects the selection found as its
    only candidates (step 5).

    The held knots are known only to their thrust standard error: at low noise the forces resolve that
    error and zeta(eps*), nearly confounded with w_T(eps*), takes it up (docs/validation.md, "False
    alarms on effect-free controls"). The candidates are the selected effects, named or not: a named one
    may need another beside it.
    """
    selected = [e for e in dict.fromkeys([*g.final, *new]) if e not in base]
    again = discover(ship, campaign, base=base, candidates=selected, ukc=ukc, thrust="prior", **settings)
    return [e for e in new if e not in again.final]


class _Evaluation(NamedTuple):
    """A fit's held-out gap, its prediction (3 x N) at the fitting samples, and the statistics of its
    prediction of the held-out tests (:func:`rudderjax.calibration.component_statistics`)."""

    gap: float
    pred: np.ndarray
    held: dict


class _HeldOut:
    """The held-out gap (tests outside the whole selection) and the fitting-sample prediction of a fit."""

    def __init__(self, problem, campaign, fit_mask, held):
        self.problem = problem
        self.pts, _, _, self.sub = campaign_arrays(campaign, fit_mask, int(fit_mask.sum()))
        self.hpts, _, _, self.hsub = campaign_arrays(campaign, held, int(held.sum()))
        self.hmeas = self.hsub.rows()

    def __call__(self, z) -> _Evaluation:
        pred_held = np.asarray(self.problem.model(z, self.hpts))
        stats = component_statistics(pred_held, self.hsub, np.ones(len(self.hsub), bool)) if len(self.hsub) else {}
        return _Evaluation(gap(pred_held, self.hmeas), np.asarray(self.problem.model(z, self.pts)), stats)


class _Sufficiency(NamedTuple):
    """Whether the grown model may name anything (step 5): the base model's cross-validation, the share of
    its excess over the noise floor the growth closed, whether that excess is above the noise, and both."""

    first: object
    closed: float
    above_noise: bool
    sufficient: bool


def _sufficiency(g, min_excess_share) -> _Sufficiency:
    first = g.history[0].current if g.history else g.cv_final
    excess = first.error - g.cv_final.floor
    closed = (first.error - g.cv_final.error) / excess if excess > 0 else 0.0
    above_noise = excess > MIN_EXCESS * g.cv_final.floor
    return _Sufficiency(first, closed, above_noise, bool(g.final) and closed >= min_excess_share and above_noise)


def _confirm(g, held_out, base, cv: _Sufficiency, min_gain, ship, say):
    """Each addition of the growth in order, named where the growth is sufficient and it shrinks the
    held-out gap by ``min_gain`` (steps 5-6): (steps, partial, named, maps, the base model's evaluation)."""
    sub = held_out.sub
    current = base_eval = held_out(g.grower.full(base)[0])
    say(f"base {list(base) or '(plain model)'}: held-out gap {current.gap:.4f}")
    steps, maps, partial, named = [], [("base", current.pred)], [], list(base)
    for h in g.history:
        if h.added is None:
            continue
        name = "+".join(h.added)
        trial = held_out(g.grower.full([*h.active, *h.added])[0])  # fitted during the growth: cached
        best = h.tried[h.added]
        gain = h.current.error - best.error
        ambiguous = [
            c[0]
            for c, r in h.tried.items()
            if len(c) == 1 and c != h.added and h.current.error - r.error >= 0.5 * gain and paired_z(r, best) < AMBIGUOUS_Z
        ]
        record = _step_record(
            name, h.scores, current, trial, sub, ship, ambiguous=ambiguous, cv_before=h.current.error, cv_after=best.error
        )
        # the held-out tests, outside the whole selection, must confirm each named step
        if not (cv.sufficient and trial.gap < (1 - min_gain) * current.gap):
            why = (
                "not confirmed by the held-out tests"
                if cv.sufficient
                else "a partial explanation"
                if cv.above_noise
                else "within the noise"
            )
            partial.append(dataclasses.replace(record, not_named=why))
        else:
            steps.append(record)
            named += list(h.added)
            maps.append((name, trial.pred))
        current = trial
    return steps, partial, named, maps, base_eval


def _report(g, held_out, ship, *, ukc, base, named, steps, partial, maps, base_eval, cv: _Sufficiency) -> DiscoveryReport:
    """The final model (the grown one, or the named subset refitted), what it leaves unexplained, the report."""
    sub = held_out.sub
    if set(named) == set(base) | set(g.final):
        final, cv_named = held_out(g.z), g.cv_final
    else:  # a model the growth did not end with: fitted and cross-validated on the same samples
        final, cv_named = held_out(g.grower.full(named)[0]), g.grower.cv(named)
    if len(maps) > 1:
        maps[-1] = (maps[-1][0], final.pred)
    rejected = [
        DiscoveryTrial("+".join(c), h.current.error, r.error, h.scores.get(c[0], {}).get("statistic", float("nan")))
        for h in g.history[-1:]
        for c, r in h.tried.items()
    ]
    regions_final = regions(final.pred, sub, ship)
    misfits = _component_misfits(cv_named, final.pred, sub, ship, regions_final) + unexplained(final.pred, sub, ship)
    misfits, attribution = _attribute(g.grower, named, misfits)
    z_named = g.z if set(named) == set(base) | set(g.final) else g.grower.full(named)[0]
    written = _written(ship, g.grower.problems[-1].coefficients(z_named), sub, misfits)
    return DiscoveryReport(
        ukc=ukc,
        regions_base=regions(base_eval.pred, sub, ship),
        regions_final=regions_final,
        base=list(base),
        gap_base=base_eval.gap,
        localisation_base=localise(base_eval.pred, sub, ship),
        steps=steps,
        rejected=rejected,
        final=named,
        gap_final=final.gap,
        heldout_base=base_eval.held,
        heldout_final=final.held,
        unexplained=misfits,
        attribution=attribution,
        localisation_final=localise(final.pred, sub, ship),
        maps=maps,
        samples=sub,
        cv=DiscoveryCV(
            base=cv.first.error, grown=g.cv_final.error, final=cv_named.error, floor=g.cv_final.floor, closed=cv.closed
        ),
        partial=partial,
        written=written,
    )


def _written(ship, coefficients, sub, misfits) -> list:
    """The term search on each component left unexplained (module :mod:`rudderjax.discovery.terms`)."""
    out = []
    components = dict.fromkeys(u["where"].split(",")[0] for u in misfits)
    for k in components:
        if k not in ("F_X", "F_Y", "F_Q", "F_T", "F_N"):
            continue
        try:
            found = search_terms(ship, coefficients, sub, k, torque_model="combined", bootstrap=20)
        except ValueError:  # too few samples of that component for the search's cross-validation
            continue
        out.append(
            {
                "component": k,
                "terms": [t.name for t in found.terms],
                "amplitudes": list(found.amplitudes),
                "formula": found.formula,
                "cv_before": found.cv_before,
                "cv_after": found.cv_after,
                "frequency": list(found.frequency),
                "ambiguous": [list(a) for a in found.ambiguous],
                "ranking": [list(r) for r in found.ranking[:5]],
            }
        )
    return out
