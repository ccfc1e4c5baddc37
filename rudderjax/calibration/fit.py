"""The fit of a campaign: one coefficient set per ukc, staged Levenberg-Marquardt from two starts.

Per under-keel clearance:

1. **Knot layout.** Every table of the start set is refined onto the union of its own knots and a
   uniform grid every ``knot_step_deg`` (:func:`rudderjax.parameters.refine_tables`); the values at
   those knots, eta and delta0 are the parameters. ``start="null"`` puts the plain model on that
   layout (constant K_m = 0.6, zeta = 1, w_T = 0, one k_H = 0.5, no uplift, no torque terms,
   eta = D_P/b, delta0 = 0): a deliberately poor start.
2. **w_T from the thrust identity** where the campaign has ``T_P`` (:func:`wake_from_thrust`); the
   knots the thrust identifies start at its values and are fitted with the forces, the thrust's information
   on them as prior rows (:func:`rudderjax.calibration.wake.thrust_prior`). Without ``T_P`` w_T is fitted with the forces.
3. **Staged Levenberg-Marquardt** (:data:`SCHEDULES`, :func:`levenberg_marquardt`).
4. **Second start.** The whole fit is repeated from a second start (the ship's coefficients if the
   first was the null model, the null model otherwise). The lower loss is kept, and the result says
   whether both reached the same loss (``same_loss``): no silent local minimum. The default
   "growth" schedule instead refits its chosen model from the null (the growth's own fit), the
   ship's set and perturbed sets until two reach the same loss (:func:`rudderjax.calibration.starts.grown_starts`, at most
   :data:`MAX_STARTS`); ``same_loss`` False says that none did.
5. **Uncertainty** (:mod:`rudderjax.calibration.uncertainty`) and the paper's statistics on the
   fitting and held-out samples.

:func:`fit_campaign` pads the samples of every ukc to a common length with zero weight, so that the
ukc of a campaign share one compilation.
"""

from __future__ import annotations

import dataclasses
import time

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..campaign import FORCES, Campaign
from ..coefficients import Coefficients, CoefficientsByUKC, plain_coefficients
from ..effects import EFFECTS
from ..model import select_coefficients
from ..parameters import BEYOND_PAPER, at_range_edge, parameters, refine_tables, relayout, unphysical
from ..ship import Ship
from ..written_terms import term_effect, with_terms
from .arrays import campaign_arrays, component_scales
from .growth import grow
from .problem import Problem
from .results import CampaignFit, FitResult, GrowthSummary
from .schedule import SCHEDULES, Growth, Staged, resolve_torque_model, stage_mask, torque_model_of, torque_tables_used
from .solver import levenberg_marquardt, stage_directions
from .starts import MAX_STARTS as MAX_STARTS  # the most starts of the default fit, named here too
from .starts import grown_starts
from .statistics import component_statistics, heldout_mask
from .uncertainty import DEFAULT_ESTIMATOR, direction_errors, identifiability, omitted_directions, standard_errors
from .wake import thrust_prior, wake_from_thrust

__all__ = ["start_coefficients", "fit_ukc", "fit_campaign", "growth_summary", "NULL_START"]

NULL_START = {"K_m": 0.6, "zeta": 1.0, "w_T": 0.0}
"""The null start (``start="null"``): :func:`rudderjax.plain_coefficients` with these constants, a
deliberately poor start (K_m = 0.6, zeta = 1, w_T = 0, one k_H = 0.5, eta = D_P/b)."""
_TORQUE = ("torque.c_P_eps", "torque.c_P_alpha", "torque.F_Q_beta", "torque.F_Q_gamma", "torque.F_Q_eps")


def start_coefficients(ship: Ship, start=None, *, ukc: float = 1.0, knot_step_deg: float = 15.0) -> Coefficients:
    """The start set of a fit on its knot layout: ``None`` the ship's set, ``"null"`` the plain model, or a set."""
    if isinstance(start, str):
        if start != "null":
            raise ValueError(f"start must be None, 'null' or a coefficient set, got {start!r}")
        layout = refine_tables(select_coefficients(ship.coefficients, ukc), knot_step_deg)
        return relayout(layout, plain_coefficients(ship, ukc, **NULL_START))
    c = ship.coefficients if start is None else start
    return refine_tables(select_coefficients(c, ukc if isinstance(c, CoefficientsByUKC) else None), knot_step_deg)


def _starts(ship, start, second_start, c_start, *, ukc, knot_step_deg):
    """(label, coefficient set) of each start."""
    first = "ship coefficients" if start is None else start if isinstance(start, str) else "given"
    starts = [(first, c_start)]
    if second_start is True:
        alt = "null" if not (isinstance(start, str) and start == "null") else None
        label = "null model" if alt == "null" else "ship coefficients"
        starts.append((label, start_coefficients(ship, alt, ukc=ukc, knot_step_deg=knot_step_deg)))
    elif second_start is not False and second_start is not None:
        starts.append(("second start", start_coefficients(ship, second_start, ukc=ukc, knot_step_deg=knot_step_deg)))
    return starts


def _stage_args(stages, pts, meas, w, scale, n_samples, D_P):
    """The residual arguments of each stage: its samples and components weighted in, the rest out."""
    out = []
    for st in stages:
        m = stage_mask(st.samples, pts[0], pts[3], D_P) & (np.arange(pts.shape[1]) < n_samples)
        comp = np.asarray([k in st.components for k in FORCES], float)
        out.append(tuple(jnp.asarray(a) for a in (pts, meas, w * m[None, :] * comp[:, None], scale, st.smoothing)))
    return out


def _run_start(problem, c, stages, stage_args, base_free, *, max_iter, tol):
    """One start through every stage: (loss, z, iterations, converged, stage log, traces)."""
    z = problem.inverse(np.asarray(parameters(c)[0]))
    log, traces, its, conv, loss = [], [], 0, True, float("nan")
    for stage, args in zip(stages, stage_args):
        free = base_free & problem.index.matches(stage.free)
        P = stage_directions(problem.names, free, stage.tied)
        trace = []
        z, loss, it, conv = levenberg_marquardt(problem, z, P, args, max_iter=max_iter, tol=tol, trace=trace)
        log.append({"stage": stage.name, "loss": loss, "iterations": it, "free": int(P.shape[1])})
        traces.append(trace)
        its += it
    return loss, z, its, conv, log, traces


def _wake(ship, sub, c_start, wake, smoothness, w_T_index):
    """w_T from the thrust identity where the campaign has T_P: (table or None, info, prior): the prior
    rows of the problem are the thrust's information on the knots it identifies (None without)."""
    has_thrust = sub.T_P is not None and np.isfinite(sub.T_P).any()
    if wake == "thrust" and not has_thrust:
        raise ValueError("wake='thrust' needs a campaign with measured T_P")
    if not (wake == "thrust" or (wake == "auto" and has_thrust)):
        return None, {"source": "fitted"}, None
    table, info = wake_from_thrust(ship, sub, c_start.w_T, smoothness=smoothness)
    # the knots the thrust identifies start at its values and are fitted with the forces, the thrust's
    # information on them as prior rows (thrust_prior)
    return table, {"source": "thrust identity (4.1)", **info}, thrust_prior(table, info, w_T_index)


def fit_ukc(
    ship: Ship,
    campaign: Campaign,
    *,
    ukc: float = 1.0,
    schedule: Growth | Staged | None = None,
    knot_step_deg: float = 15.0,
    smoothness: float = 0.01,
    heldout: np.ndarray | None = None,
    torque_model: str = "auto",
    max_iter: int = 60,
    progress=None,
) -> FitResult:
    """Fit all coefficients at one ukc (see the module docstring).

    Args:
        ship: the ship (its propeller, rudder and, for the ship's start, its coefficients).
        campaign: the campaign; the samples at ``ukc`` are used.
        schedule: :class:`Growth` (default: the plain model grown by cross-validated effects) or
            :class:`Staged` (every table value, with its start, second start, Huber loss and wake).
        knot_step_deg: the uniform knot spacing added to every table.
        smoothness: weight of the second-difference penalty.
        heldout: boolean mask over the campaign of held-out samples (not fitted; reported apart).
        torque_model: "auto" (default: the growth fits under "combined" and chooses the torque terms by
            cross-validation like the effects; the full-table schedules fit (5.3)), "2.9", "5.3", "5.12" or
            "combined". :attr:`FitResult.torque_model` names the model to evaluate the fitted set with.
        max_iter: per Levenberg-Marquardt run, the iteration limit.
        progress: a callable given a line per growth step (e.g. ``print``).
    """
    t0 = time.perf_counter()
    schedule = Growth() if schedule is None else schedule
    if not isinstance(schedule, (Growth, Staged)):
        raise TypeError(f"schedule must be Growth() or Staged(...), got {schedule!r}")
    sel = np.isclose(campaign.ukc, ukc)
    if not sel.any():
        raise ValueError(f"the campaign has no samples at ukc = {ukc}")
    held = np.zeros(len(campaign), bool) if heldout is None else np.asarray(heldout, bool)
    torque_model = resolve_torque_model(torque_model, isinstance(schedule, Growth))
    options = dict(
        ukc=ukc, t0=t0, knot_step_deg=knot_step_deg, smoothness=smoothness, torque_model=torque_model, max_iter=max_iter
    )
    if isinstance(schedule, Growth):
        return _fit_grown(ship, campaign, sel, held, progress=progress, terms=tuple(schedule.terms), **options)
    return _fit_staged(ship, campaign, sel, held, schedule, **options)


def _fit_staged(ship, campaign, sel, held, schedule: Staged, *, ukc, t0, knot_step_deg, smoothness, torque_model, max_iter):
    """fit_ukc with a :class:`Staged` schedule: the stages from every start, the uncertainty, the statistics."""
    fit_mask = sel & ~held
    start, pad_to = schedule.start, schedule.pad_to
    # the problem: layout, compiled residuals, the fitting samples and their scales
    c_start = start_coefficients(ship, start, ukc=ukc, knot_step_deg=knot_step_deg)
    n_fit = int(fit_mask.sum())
    if pad_to is not None and pad_to < n_fit:
        raise ValueError(f"pad_to = {pad_to} is below the {n_fit} fitting samples at ukc {ukc:g}")
    pts, meas, w, sub = campaign_arrays(campaign, fit_mask, n_fit if pad_to is None else int(pad_to))
    scale = component_scales(sub)
    wT_table, wake_info, prior = _wake(ship, sub, c_start, schedule.wake, smoothness, parameters(c_start)[1]("w_T"))
    problem = Problem(ship, c_start, torque_model=torque_model, smoothness=smoothness, huber=schedule.huber, prior=prior)
    unused = problem.index.matches([t for t in _TORQUE if t not in torque_tables_used(torque_model)])
    # the full-table schedules fit the paper's model: the jet swirl and the suction loss (beyond the
    # paper) are held at their start values (the growth schedule adds them where cross-validation supports them)
    held_swirl = problem.index.matches(list(BEYOND_PAPER))
    base_free = ~unused & ~held_swirl

    # the starts through the stages
    stages = SCHEDULES[schedule.name]
    stage_args = _stage_args(stages, pts, meas, w, scale, len(sub), float(ship.propeller.D_P))
    problem.set_pattern(pts, base_free)
    results = []
    for label, c in _starts(ship, start, schedule.second_start, c_start, ukc=ukc, knot_step_deg=knot_step_deg):
        c = relayout(c_start, c if wT_table is None else _with_w_T(c, wT_table))
        results.append((label, *_run_start(problem, c, stages, stage_args, base_free, max_iter=max_iter, tol=schedule.tol)))
    label, loss, z, its, conv, _, _ = min(results, key=lambda r: r[1])
    losses = [r[1] for r in results]
    same = bool(max(losses) - min(losses) <= 1e-3 * max(min(losses), 1e-12))

    stderr, identifiable, reasons = _uncertainty(
        problem, z, base_free, stage_args[-1], wake_info, unused, torque_model, sub.test_id, held_swirl
    )
    for i in np.flatnonzero(held_swirl):
        reasons[problem.names[i]] = "held at its start value: the full-table schedules fit the paper's model (growth adds it)"
    return _result(
        (problem, z, campaign, sel, held, t0),
        (stderr, identifiable, reasons),
        loss=loss,
        iterations=its,
        converged=conv,
        stages=[{"start": r[0], "loss": r[1], "stages": r[5]} for r in results],
        starts=[{"start": r[0], "loss": r[1]} for r in results],
        same_loss=same,
        wake=wake_info,
        traces=[r[6] for r in results],
        torque_model=torque_model,
    )


def _result(fit, errors, **fields) -> FitResult:
    """The :class:`FitResult` of ``fit`` = (problem, z, campaign, sel, held, t0): the fit ``z`` of ``problem``
    at the samples ``sel`` (``held`` held out), begun at ``t0``, with ``errors`` = (stderr, identifiable,
    reasons): what every schedule reports the same way (the set, the statistics, the counts), and ``fields``."""
    problem, z, campaign, sel, held, t0 = fit
    stderr, identifiable, reasons = errors
    pred, stats_fit, stats_heldout = _statistics(problem, z, campaign, sel, held)
    return FitResult(
        coefficients=problem.coefficients(z),
        index=problem.index,
        names=problem.names,
        theta=problem.forward(z),
        stderr=stderr,
        identifiable=identifiable,
        reasons=reasons,
        stats_fit=stats_fit,
        stats_heldout=stats_heldout,
        counts=campaign.select(sel & ~held).counts(),
        excluded={"held out (whole tests)": int((sel & held).sum())},
        predicted=pred,
        mask=sel,
        heldout=held[sel],
        seconds=time.perf_counter() - t0,
        **fields,
    )


def _uncertainty(problem, z, free, args, wake_info, unused, torque_model, clusters, held):
    """Standard errors (the thrust identity's for the w_T knots it fixes), identifiability and reasons;
    ``held``: the values the schedule holds (their selection bias enters a bias-aware estimator)."""
    theta = problem.forward(z)
    rows = 3 * np.shape(args[0])[1]
    stderr, no_gradient = standard_errors(
        problem, z, free, args, rows, estimator=DEFAULT_ESTIMATOR, clusters=clusters, omitted=held
    )
    identifiable, reasons = identifiability(problem.index, theta, stderr, no_gradient, unused, torque_model)
    return stderr, identifiable, reasons


def _statistics(problem, z, campaign, sel, held):
    """The model at every sample of this ukc, and the regression statistics of the fitting and held-out samples."""
    all_pts, _, _, all_sub = campaign_arrays(campaign, sel, int(sel.sum()))
    pred = np.asarray(problem.model(z, all_pts))
    held_sel = held[sel]

    def stats(mask):
        return component_statistics(pred, all_sub, mask) if mask.any() else {}

    return pred, stats(~held_sel), stats(held_sel)


def _with_w_T(c: Coefficients, table) -> Coefficients:
    return eqx.tree_at(lambda x: x.w_T, c, table)


def fit_campaign(
    ship: Ship,
    campaign: Campaign,
    *,
    ukc=None,
    heldout_fraction: float = 0.2,
    seed: int = 0,
    progress=None,
    **options,
) -> CampaignFit:
    """Fit one coefficient set per ukc of the campaign (options as :func:`fit_ukc`), held-out split by test_id.

    ``progress``: a callable given a message per ukc (e.g. ``print``).
    """
    t0 = time.perf_counter()
    levels = (
        sorted({float(x) for x in np.unique(campaign.ukc)}, reverse=True)
        if ukc is None
        else [float(x) for x in np.atleast_1d(ukc)]
    )
    held = heldout_mask(campaign, heldout_fraction, seed) if heldout_fraction else np.zeros(len(campaign), bool)
    schedule = options.pop("schedule", None) or Growth()
    if (
        isinstance(schedule, Staged) and schedule.pad_to is None
    ):  # one compilation for every ukc (the growth pads its folds itself)
        schedule = dataclasses.replace(schedule, pad_to=max(int((np.isclose(campaign.ukc, u) & ~held).sum()) for u in levels))
    per = {}
    for u in levels:
        res = per[u] = fit_ukc(ship, campaign, ukc=u, heldout=held, schedule=schedule, **options)
        if progress is not None:
            r2 = (
                ", ".join(f"{k} {s['cod']:.4f}" if s["n"] > 1 else f"{k} not measured" for k, s in res.stats_heldout.items())
                or "(nothing held out)"
            )
            how = f"after {res.iterations} iterations" if res.model is None else f"plain + {res.model.effects or 'nothing'}"
            progress(f"ukc {u:g}: loss {res.loss:.5g} {how}, held-out 1-SSE/SST {r2} ({res.seconds:.1f} s)")
    # pooled statistics over all ukc
    pred = np.full((3, len(campaign)), np.nan)
    in_fit = np.zeros(len(campaign), bool)
    for res in per.values():
        pred[:, res.mask] = res.predicted
        in_fit |= res.mask

    def pooled(mask):
        return component_statistics(pred, campaign, mask) if mask.any() else {}

    return CampaignFit(
        coefficients=CoefficientsByUKC(ukc=tuple(levels), sets=tuple(per[u].coefficients for u in levels)),
        per_ukc=per,
        stats_fit=pooled(in_fit & ~held),
        stats_heldout=pooled(in_fit & held),
        n_samples=int(in_fit.sum()),
        torque_model=_one_torque_model([r.torque_model for r in per.values()]),
        seconds=time.perf_counter() - t0,
        schedule=schedule.name,
    )


def _one_torque_model(models) -> str:
    """The torque model of a campaign's fits: theirs where they agree, else the union, "combined"."""
    return models[0] if len(set(models)) == 1 else "combined"


def _fit_grown(ship, campaign, sel, held, *, ukc, t0, progress, knot_step_deg, smoothness, torque_model, max_iter, terms=()):
    """fit_ukc with the "growth" schedule: :func:`grow`, a second start, the uncertainty, the statistics;
    the written ``terms`` are candidates beside the library's effects."""
    fit_mask = sel & ~held
    layout = start_coefficients(ship, "null", ukc=ukc, knot_step_deg=knot_step_deg)
    if terms:
        layout = with_terms(layout, terms)
    g = grow(
        ship,
        campaign,
        layout,
        ukc_mask=fit_mask,
        candidates=[*EFFECTS, *(term_effect(t) for t in terms)] if terms else None,
        torque_model=torque_model,
        smoothness=smoothness,
        max_iter=max_iter,
        progress=progress,
    )
    problem, z = g.problem, g.z
    pts, meas, w, sub = campaign_arrays(campaign, fit_mask, int(fit_mask.sum()))
    args = tuple(jnp.asarray(a) for a in (pts, meas, w, component_scales(sub), g.smoothness / smoothness))
    # more starts of the final model (the null, the ship's set, perturbed sets) until two agree
    try:
        ship_set = start_coefficients(ship, None, ukc=ukc, knot_step_deg=knot_step_deg)
    except (ValueError, KeyError):  # a ship without a set for this ukc: perturbed starts only
        ship_set = None
    moved = np.any(g.P != 0, axis=1)
    known = set(g.at_bounds)

    def new_flags(x):  # values no ship has (where the data reach) that the growth's own fit did not have
        return {
            k: v for k, v in unphysical(problem.index, problem.forward(x), moved & g.grower.reached).items() if k not in known
        }

    starts, z = grown_starts(problem, g, args, ship_set, solve=levenberg_marquardt, max_iter=max_iter, flags=new_flags)
    same = any(s["agrees"] for s in starts)
    losses = [s["loss"] for s in starts]
    stderr, no_gradient = direction_errors(
        problem,
        z,
        g.P,
        args,
        3 * pts.shape[1],
        estimator=DEFAULT_ESTIMATOR,
        clusters=sub.test_id,
        omitted=omitted_directions(problem.index, g.final),
    )
    theta = problem.forward(z)
    unused = problem.index.matches([t for t in _TORQUE if t not in torque_tables_used(torque_model)])
    identifiable, reasons = identifiability(problem.index, theta, stderr, no_gradient & moved, unused, torque_model)
    for i, nm in enumerate(problem.names):
        if not moved[i] and not unused[i]:
            reasons[nm] = "held at the plain model's value: not in the grown model (no cross-validated evidence for it)"
    growth_stage = {"stage": "growth", "loss": g.loss, "iterations": 0, "free": g.fitted_values}
    has_thrust = sub.T_P is not None and np.isfinite(sub.T_P).any()
    return _result(
        (problem, z, campaign, sel, held, t0),
        (stderr, identifiable, reasons),
        loss=min(losses),
        iterations=0,
        converged=True,
        stages=[{"start": "plain model", "loss": g.loss, "stages": [growth_stage]}],
        starts=[{k: v for k, v in st.items() if k != "z"} for st in starts],
        same_loss=same,
        wake={
            "source": "thrust identity (4.1)" if has_thrust else "fitted",
            **({"held": g.grower.wake_note} if g.grower.wake_note else {}),
        },
        model=dataclasses.replace(
            growth_summary(g, problem),
            at_bounds=unphysical(problem.index, theta, moved & g.grower.reached),
            beyond_data=unphysical(problem.index, theta, moved & ~g.grower.reached),
            at_edge=at_range_edge(problem.index, theta, moved & g.grower.reached),
        ),
        torque_model=torque_model_of(g.final) if torque_model == "combined" else torque_model,
    )


def growth_summary(g, problem) -> GrowthSummary:
    """The chosen model of a growth fit: its :class:`GrowthSummary`."""
    moved = np.any(g.P != 0, axis=1)
    return GrowthSummary(
        effects=list(g.final),
        steps=g.steps,
        rejected_last_step=g.rejected,
        cv_error=g.cv_error,
        cv_r2=g.cv_r2,
        cv_base=g.cv_base,
        folds=g.folds,
        smoothness=g.smoothness,
        fitted_values=g.fitted_values,
        left_at_null=[c for c, idx in problem.index.groups.items() if not moved[idx].any()],
        at_bounds=dict(g.at_bounds),
        locked_out=tuple(g.locked_out),
        refused=dict(g.refused),
        traded=dict(g.traded),
        unreached=tuple(g.unreached),
    )
