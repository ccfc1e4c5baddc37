"""The discrepancy workflow: find where model and measurement disagree, name the missing effect, add
it, refit, and show the gap shrink (the paper's own method, made systematic).

1. **Fit the base model** (default: the plain model of :mod:`rudderjax.effects`, plus any ``base``
   effects) on the fitting split, by Levenberg-Marquardt along the model's parameter directions with
   graduated smoothing (x100, x10, x1), the calibration's residuals and sparse Jacobians.
2. **Localise** the disagreement: the normalised residuals (model - measured)/sd of F_X, F_Y, F_Q
   binned by quadrant, test type, eps*, delta, beta and gamma; each bin's share of the residual sum of
   squares.
3. **Rank** every candidate effect by a score (Lagrange-multiplier) test of its directions at their
   null value, computed from the JAX Jacobian at the base fit, without fitting the effect:
   LM = g^T I_eff^-1 g / s^2, with g = J_e^T r the gradient along the effect's directions, I_eff =
   J_e^T J_e - J_e^T J_b (J_b^T J_b)^-1 J_b^T J_e the information left after the base directions
   J_b, s^2 the residual variance; LM ~ chi^2 with df = rank(I_eff) under the null. Candidates are
   ranked by the Wilson-Hilferty normal score of LM (comparable across df) and are significant when
   p < alpha / (number of candidates) (Bonferroni). Why the score test: it asks of every candidate the
   same question -- would the data pull this effect's parameters away from their null? -- at the cost
   of one Jacobian, so that all candidates are ranked before any is fitted.
4. **Confirm** by refitting: the leading significant candidates (``confirm_top``, by the score) are
   each refitted; a candidate counts only if the Bayesian information criterion of the fit falls and
   the held-out gap shrinks by at least ``min_gain`` (5 %) and by at least ``min_excess_share`` (half)
   of its excess over the noise (:func:`noise_gap`): an effect that only nibbles at a disagreement it
   does not explain is not named. Of those, the one with the lowest BIC is added. The score test is
   a local statement at the null; the refit decides between effects that can mimic each other
   (zeta(eps*) in quadrant 4 against the uplift, c_P(alpha) against c_P(eps*)), and BIC prefers the
   one with fewer parameters when both fit as well.
5. **Repeat** until no candidate is significant and confirmed. What is left is reported as
   *unexplained* where a bin's mean squared residual is well above the noise level (5 x the median
   over tests), never attributed to an effect that did not help.

The gap is the held-out root-mean-square residual of F_X, F_Y, F_Q, each divided by the standard
deviation of its held-out measurements, pooled over the three.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .calibration import _arrays, _levenberg_marquardt, _Problem, heldout_mask, start_coefficients, wake_from_thrust
from .campaign import FORCES, Campaign
from .effects import EFFECTS, base_directions, effect_directions
from .kinematics import quadrant
from .sensitivity import _parameter_groups, parameters
from .ship import Ship

__all__ = ["ParameterIndex", "discover", "write_discovery_report", "score_tests", "gap", "plain_coefficients"]

_STEPS = (100.0, 10.0, 1.0)


class ParameterIndex:
    """Parameter indices of each coefficient (``index("lateral.K_m")``), in knot order, and their knots."""

    def __init__(self, names):
        self.groups = {k: np.asarray(v) for k, v in _parameter_groups(names).items()}
        self._knots = {}
        for nm in names:
            if "@" in nm:
                self._knots.setdefault(nm.split("@")[0], []).append(float(nm.split("@")[1][:-3]))
        self.n = len(names)

    def __call__(self, group):
        return self.groups[group]

    def knots_deg(self, group):
        return np.asarray(self._knots.get(group, []))


def plain_coefficients(ship: Ship, ukc: float = 1.0, *, K_m: float = 0.605, zeta: float = 0.956, k_H: float = 0.5):
    """The plain model as a truth for synthetic studies: constant K_m, zeta, one k_H, eta = D_P/b,
    delta0 = 0, no uplift, no torque terms, and the ship's w_T(eps*) (the thrust measures it)."""
    from .coefficients import Coefficients, null_coefficients
    from .model import select_coefficients

    p = null_coefficients(eta=float(ship.propeller.D_P / ship.rudder.height), K_m=K_m, zeta=zeta, k_H=k_H)
    w_T = select_coefficients(ship.coefficients, ukc).w_T
    return Coefficients(w_T=w_T, longitudinal=p.longitudinal, lateral=p.lateral, torque=p.torque)


def _matrix(pairs, p):
    P = np.zeros((p, len(pairs)))
    for k, (idx, w) in enumerate(pairs):
        P[idx, k] = w
    return P


def gap(pred, meas):
    """Pooled rms of (modelled - measured) / sd(measured) over F_X, F_Y, F_Q (NaN measurements left out)."""
    terms = []
    for i in range(3):
        ok = np.isfinite(meas[i])
        if ok.sum() > 1:
            terms.append(np.mean(((pred[i][ok] - meas[i][ok]) / np.std(meas[i][ok])) ** 2))
    return float(np.sqrt(np.mean(terms)))


def noise_gap(pred, meas, test_id):
    """The gap the noise alone would leave: per component, the median over tests of the mean squared
    normalised residual, pooled as :func:`gap` pools. A disagreement confined to some tests leaves it
    near the noise level."""
    terms = []
    for i in range(3):
        ok = np.isfinite(meas[i])
        if ok.sum() > 1:
            r2 = ((pred[i] - np.where(ok, meas[i], 0.0)) / np.std(meas[i][ok])) ** 2
            per = [np.mean(r2[ok & (test_id == t)]) for t in np.unique(test_id[ok])]
            terms.append(np.median(per))
    return float(np.sqrt(np.mean(terms)))


def _chi2_sf(x, df):
    return float(jax.scipy.special.gammaincc(df / 2.0, x / 2.0)) if df > 0 else 1.0


def _wilson_hilferty(x, df):
    if df <= 0:
        return 0.0
    return float(((x / df) ** (1 / 3) - (1 - 2 / (9 * df))) / np.sqrt(2 / (9 * df)))


@dataclasses.dataclass
class _Data:
    pts: np.ndarray
    meas: np.ndarray
    w: np.ndarray
    scale: np.ndarray
    sub: Campaign


def score_tests(problem, z, P_base, candidates, index, args, *, separate):
    """Score (LM) statistic of each candidate effect at the fit ``z`` of the model with directions ``P_base``."""
    J = problem.jacobian(jnp.asarray(z), *args)
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    n_data = int(np.asarray(args[2]).sum())
    rows = 3 * np.asarray(args[0]).shape[1]
    J, r = J[:rows], r[:rows]
    Jb = J @ P_base
    s2 = float(r @ r) / max(n_data - P_base.shape[1], 1)
    Ab = Jb.T @ Jb
    Ab_inv = np.linalg.pinv(Ab, rcond=1e-12)
    r_eff = r - Jb @ (Ab_inv @ (Jb.T @ r))  # the efficient score: the residual left after the base directions
    out = {}
    for name in candidates:
        Pe = _matrix(effect_directions(name, index, separate=separate), index.n)
        if Pe.shape[1] == 0:
            continue
        Je = J @ Pe
        g = Je.T @ r_eff
        C = Je.T @ Jb
        I_eff = Je.T @ Je - C @ Ab_inv @ C.T
        evals, evecs = np.linalg.eigh(0.5 * (I_eff + I_eff.T))
        keep = evals > 1e-10 * max(float(evals.max()), 1e-300)
        df = int(keep.sum())
        proj = evecs[:, keep].T @ g
        stat = float(np.sum(proj**2 / evals[keep]) / s2)
        out[name] = {"statistic": stat, "df": df, "z": _wilson_hilferty(stat, df), "p_value": _chi2_sf(stat, df)}
    return out


def _bins(sub: Campaign, ship: Ship):
    """Named bins of the samples: quadrant, test type, eps*, delta, beta, gamma."""
    u, v, r, n = sub.u, sub.v, sub.r, sub.n
    eps = np.rad2deg(np.arctan2(u, 0.7 * np.pi * n * float(ship.propeller.D_P)))
    beta = np.rad2deg(np.arctan2(-v, u))
    gamma = np.rad2deg(np.arctan2(0.5 * r * float(ship.L_pp), u))
    q = np.asarray(quadrant(jnp.asarray(u), jnp.asarray(n)))
    out = {}
    for k in (1, 2, 3, 4):
        out[f"quadrant {k}"] = q == k
    for t in sorted(set(sub.test_type.tolist())):
        if t:
            out[f"{t} tests"] = sub.test_type == t
    for name, x, step in (("eps*", eps, 45.0), ("delta", sub.delta, 10.0), ("beta", beta, 30.0), ("gamma", gamma, 10.0)):
        x = (np.asarray(x, float) + 180.0) % 360.0 - 180.0  # +180 deg (e.g. gamma astern at r = 0) into [-180, 180)
        edges = np.arange(-180.0, 180.0 + step, step)
        for lo, hi in zip(edges[:-1], edges[1:]):
            m = (x >= lo) & (x < hi)
            if m.any():
                out[f"{name} in [{lo:g}, {hi:g}) deg"] = m
    return out


def _squares(pred, sub: Campaign):
    """Per measured component: (name, measured mask, squared residual / sd^2, NaN where not measured)."""
    for i, k in enumerate(FORCES):
        meas = getattr(sub, k)
        ok = np.isfinite(meas)
        if ok.sum() >= 2:
            yield k, ok, np.where(ok, ((pred[i] - np.where(ok, meas, 0.0)) / np.std(meas[ok])) ** 2, np.nan)


def localise(pred, sub: Campaign, ship: Ship, *, top: int = 8):
    """Bins that carry most of the residual sum of squares, per component (share of that component's SS)."""
    bins = _bins(sub, ship)
    rows = []
    for k, ok, res2 in _squares(pred, sub):
        res2 = np.where(ok, res2, 0.0)
        total = float(res2.sum()) or 1.0
        for name, m in bins.items():
            cnt = int((m & ok).sum())
            if cnt:
                rows.append(
                    {
                        "component": k,
                        "bin": name,
                        "share": float(res2[m].sum() / total),
                        "mean_square": float(res2[m].sum() / cnt),
                        "n": cnt,
                    }
                )
    rows.sort(key=lambda x: -x["share"] * x["mean_square"])
    return rows[: top * 3]


def _unexplained(pred, sub: Campaign, ship: Ship, *, factor: float = 5.0, min_share: float = 0.05):
    """Bins whose mean squared residual is above ``factor`` x the median per-test mean square."""
    rows = []
    for k, ok, res2 in _squares(pred, sub):
        per_test = [np.nanmean(res2[sub.test_id == t]) for t in np.unique(sub.test_id)]
        ref = float(np.nanmedian(per_test))
        total = float(np.nansum(res2)) or 1.0
        for name, m in _bins(sub, ship).items():
            mm = m & ok
            if mm.sum() < 3:
                continue
            ms = float(np.nanmean(res2[mm]))
            share = float(np.nansum(res2[mm]) / total)
            if ms > factor * ref and share > min_share:
                rows.append({"where": f"{k}, {name}", "share": share, "mean_square_over_noise": ms / max(ref, 1e-300)})
    rows.sort(key=lambda x: -x["share"])
    return rows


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
) -> dict:
    """Run the workflow (module docstring) at one ukc; returns the report as a dict (see :func:`write_discovery_report`)."""
    levels = sorted({float(x) for x in campaign.ukc}, reverse=True)
    ukc = levels[0] if ukc is None else float(ukc)
    say = progress or (lambda m: None)
    for b in base:
        if b not in EFFECTS:
            raise ValueError(f"unknown base effect {b!r}; the library has {list(EFFECTS)}")
    candidates = [c for c in (candidates or EFFECTS) if c not in base]
    sel = np.isclose(campaign.ukc, ukc)
    held = heldout_mask(campaign, heldout_fraction, seed, by_type=True) & sel  # every kind of test in both splits
    if not held.any() or held.sum() == sel.sum():
        raise ValueError(f"discover needs both fitting and held-out tests at ukc {ukc:g}; heldout_fraction = {heldout_fraction}")
    fit_mask = sel & ~held
    layout = start_coefficients(ship, "null", ukc=ukc)
    problem = _Problem(ship, layout, torque_model="combined", smoothness=smoothness, huber=None)
    index = ParameterIndex(problem.names)
    pts, meas, w, sub = _arrays(campaign, fit_mask, int(fit_mask.sum()))
    scale = np.asarray([float(np.nanstd(getattr(sub, k))) if np.isfinite(getattr(sub, k)).sum() > 1 else 1.0 for k in FORCES])
    hpts, hmeas, _, hsub = _arrays(campaign, held, int(held.sum()))
    hmeas = np.stack([getattr(hsub, k) for k in FORCES])
    theta0 = np.array(parameters(layout)[0])
    w_T_free = np.arange(index("w_T").size)  # w_T knots fitted with the forces: those the thrust does not fix
    if sub.T_P is not None and np.isfinite(sub.T_P).any():
        table, info = wake_from_thrust(ship, sub, layout.w_T, smoothness=smoothness)
        # knots the thrust does not fix (e.g. eps* = +-90 deg, n = 0) by periodic interpolation between those it does
        wi, ok = index("w_T"), info["stderr"] < 0.02  # an absolute band: w_T is near 0 astern
        k = index.knots_deg("w_T")
        if ok.any():
            theta0[wi] = np.interp(k, k[ok], np.asarray(table.values)[ok], period=360.0)
        w_T_free = np.flatnonzero(~ok)
    z0 = problem.inverse(theta0)
    problem.set_pattern(pts, np.ones(index.n, bool))
    args = [tuple(jnp.asarray(a) for a in (pts, meas, w, scale, f)) for f in _STEPS]

    def directions(active):
        separate = "separate_xy" in active
        pairs = base_directions(index, separate=separate, w_T_knots=w_T_free)
        for name in active:
            pairs += effect_directions(name, index, separate=separate)
        return _matrix(pairs, index.n)

    def fit(active):
        P = directions(active)
        z = z0
        for a in args:
            z, loss, _, _ = _levenberg_marquardt(problem, z, P, a, max_iter=max_iter, tol=1e-10)
        r = np.asarray(problem.residuals(jnp.asarray(z), *args[-1]))[: 3 * pts.shape[1]]
        n = int(w.sum())
        # BIC counts the parameters the data see: the rank of the data Jacobian along the directions
        JP = problem.jacobian(jnp.asarray(z), *args[-1])[: 3 * pts.shape[1]] @ P
        k = int(np.linalg.matrix_rank(JP, tol=1e-9 * max(float(np.abs(JP).max()), 1e-300) * max(JP.shape))) if JP.size else 0
        bic = n * np.log(max(float(r @ r), 1e-300) / n) + k * np.log(n)
        pred_fit = np.asarray(problem.model(jnp.asarray(z), jnp.asarray(pts)))
        pred_held = np.asarray(problem.model(jnp.asarray(z), jnp.asarray(hpts)))
        return {
            "z": z,
            "P": P,
            "loss": loss,
            "bic": float(bic),
            "gap": gap(pred_held, hmeas),
            "noise_gap": noise_gap(pred_held, hmeas, hsub.test_id),
            "pred": pred_fit,
            "pred_held": pred_held,
        }

    active = list(base)
    current = fit(active)
    say(f"base {active or '(plain model)'}: held-out gap {current['gap']:.4f}")
    report = {
        "ukc": ukc,
        "base": list(base),
        "gap_base": current["gap"],
        "localisation_base": localise(current["pred"], sub, ship),
        "steps": [],
        "rejected": [],
    }
    maps = [("base", current["pred"])]
    for _ in range(max_steps):
        remaining = [c for c in candidates if c not in active]
        if not remaining:
            break
        scores = score_tests(problem, current["z"], current["P"], remaining, index, args[-1], separate="separate_xy" in active)
        ranked = sorted(scores, key=lambda c: -scores[c]["z"])
        threshold = alpha / max(len(remaining), 1)
        significant = [c for c in ranked if scores[c]["p_value"] < threshold]
        say("  scores: " + ", ".join(f"{c} z={scores[c]['z']:.1f}" for c in ranked[:5]))
        # refit the leading significant candidates; keep the one with the lowest BIC among those that
        # also shrink the held-out gap by at least min_gain (a fitted effect that does not help is never named)
        trials = {}
        for c in significant[:confirm_top]:
            trial = fit([*active, c])
            excess = max(current["gap"] - current["noise_gap"], 0.0)  # the part of the gap above the noise
            helps = trial["gap"] < (1 - min_gain) * current["gap"] and current["gap"] - trial["gap"] >= min_excess_share * excess
            if trial["bic"] < current["bic"] and helps:
                trials[c] = trial
                continue
            report["rejected"].append(
                {
                    "effect": c,
                    "statistic": scores[c]["statistic"],
                    "gap_before": current["gap"],
                    "gap_after": trial["gap"],
                    "bic_change": trial["bic"] - current["bic"],
                }
            )
            say(f"  {c}: significant but not confirmed (gap {current['gap']:.4f} -> {trial['gap']:.4f})")
        if not trials:
            break
        c = min(trials, key=lambda k: trials[k]["bic"])
        trial = trials[c]
        e = EFFECTS[c]
        report["steps"].append(
            {
                "effect": c,
                "description": e.description,
                "section": e.section,
                "where": f"{e.description} ({e.where}); largest residual share before: "
                + ", ".join(
                    f"{x['component']} {x['bin']} ({x['share']:.0%})" for x in localise(current["pred"], sub, ship, top=2)[:2]
                ),
                "statistic": scores[c]["statistic"],
                "df": scores[c]["df"],
                "z": scores[c]["z"],
                "p_value": scores[c]["p_value"],
                "gap_before": current["gap"],
                "gap_after": trial["gap"],
                "candidates": {k: scores[k] for k in ranked},
            }
        )
        say(f"  added {c}: gap {current['gap']:.4f} -> {trial['gap']:.4f}")
        active.append(c)
        current = trial
        maps.append((c, current["pred"]))
    report["final"] = active
    report["gap_final"] = current["gap"]
    report["unexplained"] = _unexplained(current["pred"], sub, ship)
    report["localisation_final"] = localise(current["pred"], sub, ship)
    report["_maps"] = maps
    report["_sub"] = sub
    return report


def _residual_maps(report, ship, path):
    from .app.plots import _plt

    plt = _plt()
    maps, sub = report["_maps"], report["_sub"]
    eps = np.rad2deg(np.arctan2(sub.u, 0.7 * np.pi * sub.n * float(ship.propeller.D_P)))
    e_edges, d_edges = np.arange(-180, 181, 30.0), np.arange(-40, 41, 10.0)
    fig, axes = plt.subplots(len(maps), 3, figsize=(12, 2.8 * len(maps)), squeeze=False)
    for row, (label, pred) in enumerate(maps):
        for i, k in enumerate(FORCES):
            meas = getattr(sub, k)
            ok = np.isfinite(meas)
            res = np.where(ok, (pred[i] - np.where(ok, meas, 0.0)) / np.std(meas[ok]), 0.0)
            num, _, _ = np.histogram2d(eps, sub.delta, bins=(e_edges, d_edges), weights=res**2 * ok)
            cnt, _, _ = np.histogram2d(eps, sub.delta, bins=(e_edges, d_edges), weights=ok.astype(float))
            rms = np.sqrt(np.where(cnt > 0, num / np.maximum(cnt, 1), np.nan))
            ax = axes[row, i]
            im = ax.pcolormesh(
                e_edges, d_edges, rms.T, vmin=0, vmax=max(0.05, float(np.nanmax(rms)) if np.isfinite(rms).any() else 0.05)
            )
            fig.colorbar(im, ax=ax)
            for x in (-90, 0, 90):
                ax.axvline(x, color="w", lw=0.6, ls="--")
            ax.set_title(f"after {label}: rms {k} residual / sd", fontsize=8)
            ax.set_xlabel("eps* [deg]", fontsize=7)
            ax.set_ylabel("delta [deg]", fontsize=7)
            ax.tick_params(labelsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_discovery_report(report, ship, out_dir) -> list:
    """Write report.json, report.md and residual_maps.png (the residual maps before and after each step)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = {k: v for k, v in report.items() if not k.startswith("_")}
    (out / "report.json").write_text(json.dumps(doc, indent=1, default=float))
    _residual_maps(report, ship, out / "residual_maps.png")
    lines = [
        f"# Discrepancy report (ukc {report['ukc']:g})",
        "",
        f"Base model: plain model + {report['base'] or 'nothing'}; held-out gap {report['gap_base']:.4f} "
        "(pooled rms of (modelled - measured)/sd over F_X, F_Y, F_Q).",
        "",
        "## Where the base model disagrees (share of each component's residual sum of squares)",
        "",
        "| component | bin | share | mean square | n |",
        "|---|---|---|---|---|",
    ]
    for x in report["localisation_base"][:12]:
        lines.append(f"| {x['component']} | {x['bin']} | {x['share']:.1%} | {x['mean_square']:.3g} | {x['n']} |")
    lines += [
        "",
        "## Steps",
        "",
        "| step | effect | score statistic (df) | normal score | gap before | gap after |",
        "|---|---|---|---|---|---|",
    ]
    for i, s in enumerate(report["steps"], 1):
        stat = f"{s['statistic']:.4g} ({s['df']})"
        cells = (i, s["effect"], stat, f"{s['z']:.1f}", f"{s['gap_before']:.4f}", f"{s['gap_after']:.4f}")
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    for s in report["steps"]:
        lines += ["", f"- **{s['effect']}** ({s['section']}): {s['where']}."]
    if report["rejected"]:
        lines += ["", "Significant in the score test but not confirmed by the refit (not named):", ""]
        lines += [
            f"- {r['effect']}: gap {r['gap_before']:.4f} -> {r['gap_after']:.4f}, BIC change {r['bic_change']:+.1f}"
            for r in report["rejected"]
        ]
    lines += ["", f"Final model: plain + {report['final'] or 'nothing'}; held-out gap {report['gap_final']:.4f}.", ""]
    if report["unexplained"]:
        lines += ["## Unexplained (no library effect helps)", ""]
        lines += [
            f"- {u['where']}: {u['share']:.0%} of the residual, {u['mean_square_over_noise']:.1f} x the noise level"
            for u in report["unexplained"]
        ]
    else:
        lines += ["Nothing left above the noise level."]
    lines += ["", "![residual maps](residual_maps.png)", ""]
    (out / "report.md").write_text("\n".join(lines))
    return [out / "report.json", out / "report.md", out / "residual_maps.png"]
