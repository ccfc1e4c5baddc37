"""The discrepancy workflow: find where model and measurement disagree, name the missing effect, add
it, refit, and show the gap shrink (the paper's own method, made systematic).

1. **Fit the base model** (default: the plain model of :mod:`rudderjax.effects`, plus any
   ``base`` effects) on the fitting split, by Levenberg-Marquardt along the model's parameter
   directions with graduated smoothing (x100, x10, x1), the calibration's residuals and sparse Jacobians.
2. **Localise** the disagreement: the normalised residuals (model - measured)/sd of F_X, F_Y, F_Q
   binned by quadrant, test type, eps*, delta, beta and gamma; each bin's share of the residual sum of
   squares (:mod:`rudderjax.discovery.localise`).
3. **Rank** every candidate effect by a score (Lagrange-multiplier) test of its directions at their
   null value, computed from the Jacobian at the base fit, without fitting the effect
   (:func:`rudderjax.discovery.score_tests`). Candidates are ranked by the Wilson-Hilferty normal
   score of LM (comparable across df) and are significant when p < alpha / (number of candidates)
   (Bonferroni). The score test asks of every candidate the same question -- would the data pull this
   effect's parameters away from their null? -- at the cost of one Jacobian.
4. **Confirm** by refitting: the leading significant candidates (``confirm_top``, by the score) are
   each refitted; a candidate counts only if the Bayesian information criterion of the fit falls and
   the held-out gap shrinks by at least ``min_gain`` (5 %) and by at least ``min_excess_share`` (half)
   of its excess over the noise (:func:`noise_gap`). Of those, the one with the lowest BIC is added:
   the refit decides between effects that can mimic each other (zeta(eps*) in quadrant 4 against
   the uplift, c_P(alpha) against c_P(eps*)), and BIC prefers the one with fewer parameters.
5. **Repeat** until no candidate is significant and confirmed. What is left is reported as
   *unexplained* where a bin's mean squared residual is well above the noise level (5 x the median
   over tests), never attributed to an effect that did not help.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..calibration import (
    Problem,
    campaign_arrays,
    directions_matrix,
    heldout_mask,
    levenberg_marquardt,
    score_tests,
    start_coefficients,
    wake_from_thrust,
)
from ..campaign import FORCES, Campaign
from ..coefficients import Coefficients, null_coefficients
from ..effects import EFFECTS, base_directions, effect_directions
from ..model import select_coefficients
from ..parameters import parameters
from ..ship import Ship
from .localise import gap, localise, noise_gap, unexplained
from .report import DiscoveryReport

__all__ = ["discover", "plain_coefficients"]

_STEPS = (100.0, 10.0, 1.0)  # the graduated smoothing of every fit


def plain_coefficients(ship: Ship, ukc: float = 1.0, *, K_m: float = 0.605, zeta: float = 0.956, k_H: float = 0.5):
    """The plain model as a truth for synthetic studies: constant K_m, zeta, one k_H, eta = D_P/b,
    delta0 = 0, no uplift, no torque terms, and the ship's w_T(eps*) (the thrust measures it)."""
    p = null_coefficients(eta=float(ship.propeller.D_P / ship.rudder.height), K_m=K_m, zeta=zeta, k_H=k_H)
    w_T = select_coefficients(ship.coefficients, ukc).w_T
    return Coefficients(w_T=w_T, longitudinal=p.longitudinal, lateral=p.lateral, torque=p.torque, swirl=p.swirl)


class _Workflow:
    """The fitting and held-out data of one ukc, the problem on the plain model's layout, and the fit
    of the model with a list of active effects."""

    def __init__(self, ship, campaign, fit_mask, held, *, ukc, smoothness, max_iter):
        self.ship, self.max_iter = ship, max_iter
        layout = start_coefficients(ship, "null", ukc=ukc)
        self.problem = Problem(ship, layout, torque_model="combined", smoothness=smoothness, huber=None)
        self.index = self.problem.index
        self.pts, meas, self.w, self.sub = campaign_arrays(campaign, fit_mask, int(fit_mask.sum()))
        sub = self.sub
        scale = np.asarray([float(np.nanstd(getattr(sub, k))) if np.isfinite(getattr(sub, k)).sum() > 1 else 1.0 for k in FORCES])
        self.hpts, _, _, self.hsub = campaign_arrays(campaign, held, int(held.sum()))
        self.hmeas = np.stack([getattr(self.hsub, k) for k in FORCES])
        theta0 = np.array(parameters(layout)[0])
        self.w_T_free = self._wake(theta0, layout, smoothness)
        self.z0 = self.problem.inverse(theta0)
        self.problem.set_pattern(self.pts, np.ones(self.index.n, bool))
        self.args = [tuple(jnp.asarray(a) for a in (self.pts, meas, self.w, scale, f)) for f in _STEPS]

    def _wake(self, theta0, layout, smoothness):
        """The w_T knots fitted with the forces (those the thrust does not fix); ``theta0`` takes the
        thrust identity's values at the others (in place)."""
        index, sub = self.index, self.sub
        if sub.T_P is None or not np.isfinite(sub.T_P).any():
            return np.arange(index("w_T").size)
        table, info = wake_from_thrust(self.ship, sub, layout.w_T, smoothness=smoothness)
        # knots the thrust does not fix (e.g. eps* = +-90 deg, n = 0) by periodic interpolation between those it does
        wi, ok = index("w_T"), info["stderr"] < 0.02  # an absolute band: w_T is near 0 astern
        k = index.knots_deg("w_T")
        if ok.any():
            theta0[wi] = np.interp(k, k[ok], np.asarray(table.values)[ok], period=360.0)
        return np.flatnonzero(~ok)

    def directions(self, active) -> np.ndarray:
        separate = "separate_xy" in active
        pairs = base_directions(self.index, separate=separate, w_T_knots=self.w_T_free)
        for name in active:
            pairs += effect_directions(name, self.index, separate=separate)
        return directions_matrix(pairs, self.index.n)

    def fit(self, active) -> dict:
        """Fit the model with the ``active`` effects: z, P, loss, BIC, held-out gap and predictions."""
        problem, rows = self.problem, 3 * self.pts.shape[1]
        P = self.directions(active)
        z = self.z0
        for a in self.args:
            z, loss, _, _ = levenberg_marquardt(problem, z, P, a, max_iter=self.max_iter, tol=1e-10)
        r = np.asarray(problem.residuals(jnp.asarray(z), *self.args[-1]))[:rows]
        n = int(self.w.sum())
        # BIC counts the parameters the data see: the rank of the data Jacobian along the directions
        JP = problem.jacobian(jnp.asarray(z), *self.args[-1])[:rows] @ P
        k = int(np.linalg.matrix_rank(JP, tol=1e-9 * max(float(np.abs(JP).max()), 1e-300) * max(JP.shape))) if JP.size else 0
        bic = n * np.log(max(float(r @ r), 1e-300) / n) + k * np.log(n)
        pred_held = np.asarray(problem.model(z, self.hpts))
        return {
            "z": z,
            "P": P,
            "loss": loss,
            "bic": float(bic),
            "gap": gap(pred_held, self.hmeas),
            "noise_gap": noise_gap(pred_held, self.hmeas, self.hsub.test_id),
            "pred": np.asarray(problem.model(z, self.pts)),
            "pred_held": pred_held,
        }

    def confirmed(self, current, active, significant, scores, rejected, say, *, min_gain, min_excess_share):
        """Refit the leading significant candidates; those whose BIC falls and that shrink the held-out
        gap enough (module docstring), by name. The others are appended to ``rejected``."""
        trials = {}
        for c in significant:
            trial = self.fit([*active, c])
            excess = max(current["gap"] - current["noise_gap"], 0.0)  # the part of the gap above the noise
            helps = trial["gap"] < (1 - min_gain) * current["gap"] and current["gap"] - trial["gap"] >= min_excess_share * excess
            if trial["bic"] < current["bic"] and helps:
                trials[c] = trial
                continue
            rejected.append(
                {
                    "effect": c,
                    "statistic": scores[c]["statistic"],
                    "gap_before": current["gap"],
                    "gap_after": trial["gap"],
                    "bic_change": trial["bic"] - current["bic"],
                }
            )
            say(f"  {c}: significant but not confirmed (gap {current['gap']:.4f} -> {trial['gap']:.4f})")
        return trials


def _step_record(name, scores, ranked, current, trial, sub, ship) -> dict:
    e = EFFECTS[name]
    before = localise(current["pred"], sub, ship, top=2)[:2]
    return {
        "effect": name,
        "description": e.description,
        "section": e.section,
        "where": f"{e.description} ({e.where}); largest residual share before: "
        + ", ".join(f"{x['component']} {x['bin']} ({x['share']:.0%})" for x in before),
        "statistic": scores[name]["statistic"],
        "df": scores[name]["df"],
        "z": scores[name]["z"],
        "p_value": scores[name]["p_value"],
        "gap_before": current["gap"],
        "gap_after": trial["gap"],
        "candidates": {k: scores[k] for k in ranked},
    }


def _split(campaign, ukc, heldout_fraction, seed):
    sel = np.isclose(campaign.ukc, ukc)
    held = heldout_mask(campaign, heldout_fraction, seed, by_type=True) & sel  # every kind of test in both splits
    if not held.any() or held.sum() == sel.sum():
        raise ValueError(f"discover needs both fitting and held-out tests at ukc {ukc:g}; heldout_fraction = {heldout_fraction}")
    return sel & ~held, held


def discover(
    ship: Ship,
    campaign: Campaign,
    *,
    base=(),
    candidates=None,
    ukc: float | None = None,
    heldout_fraction: float = 0.2,
    seed: int = 0,
    alpha: float = 0.01,
    max_steps: int = 6,
    smoothness: float = 0.01,
    max_iter: int = 40,
    confirm_top: int = 3,
    min_gain: float = 0.05,
    min_excess_share: float = 0.5,
    progress=None,
) -> DiscoveryReport:
    """Run the workflow (module docstring) at one ukc (default: the largest in the campaign).

    Args:
        base: effects already in the base model; candidates: the effects to try (default: the library).
        heldout_fraction, seed: the held-out split, by test and stratified by test type.
        alpha: family-wise significance level of the score tests (Bonferroni over the candidates).
        max_steps: the most effects added; confirm_top: the leading significant candidates refitted per step.
        min_gain, min_excess_share: the held-out gain a candidate must bring (module docstring).
        progress: a callable given a line per step (e.g. ``print``).
    """
    ukc = max(float(x) for x in campaign.ukc) if ukc is None else float(ukc)
    say = progress or (lambda m: None)
    for b in base:
        if b not in EFFECTS:
            raise ValueError(f"unknown base effect {b!r}; the library has {list(EFFECTS)}")
    candidates = [c for c in (candidates or EFFECTS) if c not in base]
    fit_mask, held = _split(campaign, ukc, heldout_fraction, seed)
    wf = _Workflow(ship, campaign, fit_mask, held, ukc=ukc, smoothness=smoothness, max_iter=max_iter)
    sub = wf.sub
    active = list(base)
    current = wf.fit(active)
    say(f"base {active or '(plain model)'}: held-out gap {current['gap']:.4f}")
    gap_base, localisation_base = current["gap"], localise(current["pred"], sub, ship)
    steps, rejected, maps = [], [], [("base", current["pred"])]
    for _ in range(max_steps):
        remaining = [c for c in candidates if c not in active]
        if not remaining:
            break
        scores = score_tests(
            wf.problem, current["z"], current["P"], remaining, wf.index, wf.args[-1], separate="separate_xy" in active
        )
        ranked = sorted(scores, key=lambda c: -scores[c]["z"])
        threshold = alpha / max(len(remaining), 1)
        significant = [c for c in ranked if scores[c]["p_value"] < threshold]
        say("  scores: " + ", ".join(f"{c} z={scores[c]['z']:.1f}" for c in ranked[:5]))
        trials = wf.confirmed(
            current,
            active,
            significant[:confirm_top],
            scores,
            rejected,
            say,
            min_gain=min_gain,
            min_excess_share=min_excess_share,
        )
        if not trials:
            break
        c = min(trials, key=lambda k: trials[k]["bic"])
        steps.append(_step_record(c, scores, ranked, current, trials[c], sub, ship))
        say(f"  added {c}: gap {current['gap']:.4f} -> {trials[c]['gap']:.4f}")
        active.append(c)
        current = trials[c]
        maps.append((c, current["pred"]))
    return DiscoveryReport(
        ukc=ukc,
        base=list(base),
        gap_base=gap_base,
        localisation_base=localisation_base,
        steps=steps,
        rejected=rejected,
        final=active,
        gap_final=current["gap"],
        unexplained=unexplained(current["pred"], sub, ship),
        localisation_final=localise(current["pred"], sub, ship),
        maps=maps,
        samples=sub,
    )
