"""What a calibration writes: the fitted coefficients, ``report.json``, a markdown report and plots.

``report.json`` (per measured component, in the frame it was measured in: F_X, F_Y in ship axes, F_T,
F_N in rudder axes, F_Q; the statistics of :func:`rudderjax.calibration.regression_stats`: cod = 1 -
SSE/SST of the prediction, nrmse, rmse in N or N m, n, and the paper's trend line slope, intercept,
trend_r2)::

    {"n_samples": N,
     "components": {"F_T": {"cod", "nrmse", "rmse", "n", "slope", "intercept", "trend_r2", "measured"}, ...},
     "per_ukc": {"1.0": {"F_T": {...}, ...}, ...},          # fitting samples
     "heldout": {...same shape as components...},            # held-out tests (out of sample)
     "heldout_per_ukc": {...same shape as per_ukc...},
     "heldout_by_test_type": {"drift": {...same shape as components...}, ...},
     "verdicts": {"F_T": {"verdict", "basis", "cod", "noise_sd", "noise_triples", "noise_allows_cod",
                  "error_over_noise", "where", "where_share"}, ...},
     "coefficients": "coefficients.json",                    # accepted by forcemap and sweep
     "fit": {"torque_model", "schedule", "seconds", "ukc": {"1.0": {"loss", "iterations",
             "converged", "starts": [{"start", "loss"}], "same_loss", "stages", "counts",
             "excluded", "wake": {"source", "used", "excluded"}, "identifiable", "not_identifiable":
             {name: reason}}}}}
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..calibration.statistics import component_statistics
from ..campaign import COMPONENTS, Campaign
from ..coefficient_files import save_coefficients
from ..kinematics import apparent_loading_angle, drift_angle
from ..model import select_coefficients
from ..parameters import parameters, relayout
from .verdicts import verdict_lines

if TYPE_CHECKING:
    from matplotlib.figure import Figure

REPORT_FILES = ("coefficients.json", "report.json", "report.md", "scatter.png", "tables.png", "residuals.png")

__all__ = [
    "REPORT_FILES",
    "json_safe",
    "marked",
    "predicted_rows",
    "by_test_type",
    "statistics_table",
    "model_dict",
    "write_fit_report",
    "ukc_key",
    "report_dict",
    "fit_scatter",
    "fit_tables",
    "fit_residuals",
]

_UNITS = {"F_X": "N", "F_Y": "N", "F_T": "N", "F_N": "N", "F_Q": "N m"}


def ukc_key(u: float) -> str:
    """The ukc as a report key: "1.0", "0.5", "0.2", "0.1"."""
    return repr(float(u))


def json_safe(x):
    """JSON-safe copy (NaN -> None, numpy -> python)."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def marked(stats: dict) -> dict:
    """Per component, its statistics, or ``{"measured": false, "n": ...}`` where it was not measured
    (fewer than two finite values): never NaN in a report."""
    out = {}
    for k in COMPONENTS:
        s = stats.get(k)
        if s is None:
            continue
        ok = s.get("n", 0) >= 2 and all(np.isfinite(s[f]) for f in ("cod", "nrmse", "rmse", "slope", "intercept", "trend_r2"))
        out[k] = {**s, "measured": True} if ok else {"measured": False, "n": int(s.get("n", 0))}
    return out


def model_dict(m) -> dict:
    """A :class:`rudderjax.calibration.GrowthSummary` as ``report.json`` holds it (docs/files.md)."""
    return {
        "schedule": "growth",
        "effects": list(m.effects),
        "steps": [dataclasses.asdict(s) for s in m.steps],
        "rejected_last_step": [dataclasses.asdict(t) for t in m.rejected_last_step],
        "cv_error": m.cv_error,
        "cv_r2": dict(m.cv_r2),
        "cv_base": {"error": m.cv_base.error, "r2": dict(m.cv_base.r2)},
        "folds": m.folds,
        "smoothness": m.smoothness,
        "fitted_values": m.fitted_values,
        "left_at_null": list(m.left_at_null),
        "at_bounds": dict(m.at_bounds),
        "locked_out": list(m.locked_out),
        "refused": dict(m.refused),
        "traded": dict(m.traded),
        "unreached": list(m.unreached),
        "beyond_data": dict(m.beyond_data),
        "at_edge": dict(m.at_edge),
    }


def predicted_rows(fit, campaign: Campaign):
    """(the fit's model rows at every sample of ``campaign``, 3 x N, NaN outside the fit's ukc; the held-out
    mask) of a :class:`rudderjax.calibration.CampaignFit`."""
    pred, held = np.full((3, len(campaign)), np.nan), np.zeros(len(campaign), bool)
    for r in fit.per_ukc.values():
        pred[:, r.mask] = r.predicted
        held[np.flatnonzero(r.mask)[r.heldout]] = True
    return pred, held


def by_test_type(pred, campaign: Campaign, mask) -> dict:
    """:func:`marked` statistics per test type of the samples in ``mask``."""
    types = sorted(set(campaign.test_type[mask].tolist()))
    return {t or "(no type)": marked(component_statistics(pred, campaign, mask & (campaign.test_type == t))) for t in types}


def report_dict(fit, *, coefficients_file: str = "coefficients.json", campaign=None, ship=None) -> dict:
    """The content of ``report.json`` for a :class:`rudderjax.calibration.CampaignFit`; with the campaign
    and the ship, the held-out statistics per test type and the verdicts (:mod:`rudderjax.app.verdicts`)."""
    per_ukc = {ukc_key(u): marked(r.stats_fit) for u, r in fit.per_ukc.items()}
    held = {ukc_key(u): marked(r.stats_heldout) for u, r in fit.per_ukc.items()}
    details = {}
    for u, r in fit.per_ukc.items():
        wake = {k: v for k, v in r.wake.items() if k in ("source", "used", "excluded", "held")}
        details[ukc_key(u)] = {
            "loss": r.loss,
            "iterations": r.iterations,
            "converged": r.converged,
            "starts": r.starts,
            "same_loss": r.same_loss,
            "stages": r.stages,
            "counts": r.counts,
            "excluded": r.excluded,
            "wake": wake,
            "identifiable": int(np.sum(r.identifiable)),
            "parameters": len(r.names),
            "not_identifiable": r.reasons,
            "seconds": r.seconds,
            **({"model": model_dict(r.model)} if r.model is not None else {}),
        }
    extra = {}
    if campaign is not None:
        from .verdicts import component_verdicts

        pred, held_mask = predicted_rows(fit, campaign)
        in_fit = np.isfinite(pred).any(axis=0)
        basis, stats, mask = "held-out tests", marked(fit.stats_heldout), held_mask
        if not held_mask.any():
            basis, stats, mask = "fitting samples (nothing held out)", marked(fit.stats_fit), in_fit
        extra = {
            "heldout_by_test_type": by_test_type(pred, campaign, held_mask) if held_mask.any() else {},
            "verdicts": component_verdicts(stats, campaign.select(in_fit), pred[:, in_fit], ship, basis=basis, mask=mask[in_fit]),
        }
    return json_safe(
        {
            "n_samples": fit.n_samples,
            "components": marked(fit.stats_fit),
            "per_ukc": per_ukc,
            "heldout": marked(fit.stats_heldout),
            "heldout_per_ukc": held,
            **extra,
            "coefficients": coefficients_file,
            "fit": {"torque_model": fit.torque_model, "schedule": fit.schedule, "seconds": fit.seconds, "ukc": details},
        }
    )


def fit_scatter(fit, campaign: Campaign) -> Figure:
    """Modelled against measured, per measured row (F_X or F_T, F_Y or F_N, F_Q) and ukc, fitted and held-out samples apart."""
    levels = list(fit.per_ukc)
    from matplotlib.figure import Figure  # matplotlib only when a figure is drawn

    fig = Figure(figsize=(3.2 * len(levels), 9))
    axes = fig.subplots(3, len(levels), squeeze=False)
    for j, u in enumerate(levels):
        r = fit.per_ukc[u]
        sub = campaign.select(r.mask)
        for i, (k, meas) in enumerate(zip(sub.row_names, sub.rows())):
            ax = axes[i, j]
            mod = r.predicted[i]
            if np.isfinite(meas).sum() < 2:
                ax.text(0.5, 0.5, f"{k} not measured", ha="center", va="center", transform=ax.transAxes)
                ax.set_axis_off()
                continue
            for sel, colour, label in ((~r.heldout, "0.6", "fitted"), (r.heldout, "C3", "held out")):
                ax.plot(meas[sel], mod[sel], ".", ms=2, color=colour, label=label)
            lim = np.nanmax(np.abs(meas)) * 1.05 if np.isfinite(meas).any() else 1.0
            ax.plot([-lim, lim], [-lim, lim], "k-", lw=0.6)
            s = r.stats_heldout.get(k) or r.stats_fit.get(k, {})
            split = "held out" if r.stats_heldout.get(k) else "fit"
            ax.set_title(f"ukc {u:g}, {k}: 1-SSE/SST {s.get('cod', float('nan')):.4f} ({split})", fontsize=9)
            unit = _UNITS.get(k.split("|")[0], "N")
            ax.set_xlabel(f"measured {k} [{unit}]", fontsize=8)
            ax.set_ylabel(f"modelled {k} [{unit}]", fontsize=8)
    axes[0, 0].legend(fontsize=7, markerscale=4)
    fig.tight_layout()
    return fig


def fit_tables(fit, truth=None) -> Figure:
    """The fitted tables (every coefficient with an identifiable knot), +-2 standard errors, and the truth if given."""
    r0 = next(iter(fit.per_ukc.values()))
    groups = [g for g in r0.index.groups if r0.index.is_table(g)]
    groups = [g for g in groups if any(r.identifiable[r.index(g)].any() for r in fit.per_ukc.values())]
    ncol = 4
    nrow = max(1, -(-len(groups) // ncol))
    from matplotlib.figure import Figure  # matplotlib only when a figure is drawn

    fig = Figure(figsize=(4 * ncol, 2.6 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for ax in axes.ravel()[len(groups) :]:
        ax.axis("off")
    for ax, g in zip(axes.ravel(), groups):
        for c, (u, r) in enumerate(fit.per_ukc.items()):
            sel = r.index(g)
            knots = r.index.knots_deg(g)
            th, se, ok = r.theta[sel], r.stderr[sel], r.identifiable[sel]
            colour = f"C{c}"
            ax.plot(knots, th, "-", color=colour, lw=1, label=f"ukc {u:g}")
            band = np.where(np.isfinite(se), 2 * se, np.nan)
            ax.fill_between(knots, th - band, th + band, where=ok, color=colour, alpha=0.25, lw=0)
            ax.plot(knots[~ok], th[~ok], "x", color=colour, ms=3)
            if truth is not None:
                t = np.asarray(parameters(relayout(r.coefficients, select_coefficients(truth, u)))[0])[sel]
                ax.plot(knots, t, "k--", lw=0.8, label="truth" if c == 0 else None)
        ax.set_title(g, fontsize=9)
        ax.set_xlim(-180, 180)
        ax.set_xticks([-180, -90, 0, 90, 180])
        ax.tick_params(labelsize=7)
    if groups:
        axes.ravel()[0].legend(fontsize=7)
    else:  # a plain or small model: no table has an identifiable knot, said instead of an empty panel
        msg = "no table value is identifiable in this fit\n(report.md gives the fitted values and why each is not identifiable)"
        axes.ravel()[0].text(0.02, 0.5, msg, fontsize=9, va="center", transform=axes.ravel()[0].transAxes)
    fig.suptitle("fitted tables (knot in deg), +-2 standard errors where identifiable, x: not identifiable", fontsize=10)
    fig.tight_layout()
    return fig


def fit_residuals(fit, campaign: Campaign, ship) -> Figure:
    """Residuals (modelled - measured) of the measured rows (F_X or F_T, F_Y or F_N, F_Q) against eps*,
    delta and beta, per ukc."""
    from matplotlib.figure import Figure  # matplotlib only when a figure is drawn

    fig = Figure(figsize=(12, 8.5))
    axes = fig.subplots(3, 3, squeeze=False)
    for c, (u, r) in enumerate(fit.per_ukc.items()):
        sub = campaign.select(r.mask)
        eps = np.rad2deg(np.asarray(apparent_loading_angle(sub.u, sub.n, D_P=float(ship.propeller.D_P))))
        beta = np.rad2deg(np.asarray(drift_angle(sub.u, sub.v)))
        for i, (k, meas) in enumerate(zip(sub.row_names, sub.rows())):
            res = r.predicted[i] - meas
            for j, (x, lab) in enumerate(((eps, "eps* [deg]"), (sub.delta, "delta [deg]"), (beta, "beta [deg]"))):
                ax = axes[i, j]
                ax.plot(x, res, ".", ms=1.5, color=f"C{c}", label=f"ukc {u:g}" if i == j == 0 else None)
                ax.axhline(0, color="k", lw=0.5)
                ax.set_xlabel(lab, fontsize=8)
                ax.set_ylabel(f"{k} modelled - measured [{_UNITS.get(k.split('|')[0], 'N')}]", fontsize=8)
                ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7, markerscale=4)
    fig.tight_layout()
    return fig


def _model_section(m) -> list:
    """The markdown lines of a grown model: each addition with its cross-validated gain, the result."""
    r2 = ", ".join(f"{k} {v:.4f}" for k, v in m["cv_r2"].items())
    r2_base = ", ".join(f"{k} {v:.4f}" for k, v in m["cv_base"]["r2"].items())
    lines = [
        f"Model (schedule `growth`, {m['folds']}-fold cross-validation by test): plain model + "
        f"{', '.join(f'`{e}`' for e in m['effects']) or 'nothing'}; {m['fitted_values']} values fitted; "
        f"smoothness {m['smoothness']:g}.",
        "",
        f"Cross-validated R^2: {r2} (plain model: {r2_base}).",
        "",
        "| step | effect | cross-validated error before | after |",
        "|---|---|---|---|",
    ]
    lines += [f"| {s['action']} | {s['effect']} | {s['cv_before']:.4g} | {s['cv_after']:.4g} |" for s in m["steps"]]
    if m["rejected_last_step"]:
        tried = ", ".join(f"{r['effect']} ({r['cv_after']:.4g})" for r in m["rejected_last_step"])
        lines += ["", f"Tried last and not added (error after): {tried}."]
    lines += ["", "Left at their null value for lack of evidence: " + (", ".join(m["left_at_null"]) or "none") + ".", ""]
    if m.get("at_bounds"):
        lines += ["**Values no ship has in the final fit:** " + "; ".join(m["at_bounds"].values()) + ".", ""]
    if m.get("at_edge"):
        lines += [
            "**At an edge of their range** (the data push them as far as it goes): " + "; ".join(m["at_edge"].values()) + ".",
            "",
        ]
    if m.get("locked_out"):
        lines += [
            "The score test could not test "
            + ", ".join(m["locked_out"])
            + " at some step (the model's gradient along it vanished at that fit); cross-validated all the same.",
            "",
        ]
    if m.get("beyond_data"):
        lines += [
            "Beyond the data (no sample reaches them; the smoothness extrapolates them, do not use the set there): "
            + "; ".join(m["beyond_data"].values())
            + ".",
            "",
        ]
    if m.get("unreached"):
        lines += ["Could not be tested, no measured sample reaches them: " + ", ".join(m["unreached"]) + ".", ""]
    if m.get("refused"):
        why = "; ".join(f"{k} ({', '.join(v.values())})" for k, v in m["refused"].items())
        lines += [f"Not added for values no ship has: {why}.", ""]
    if m.get("traded"):
        why = "; ".join(f"{k} (raises {', '.join(v)})" for k, v in m["traded"].items())
        lines += [f"Not added for trading one component for another beyond its noise: {why}.", ""]
    return lines


def _ukc_section(key, d) -> list:
    """The markdown lines of one ukc: the grown model, starts, w_T, samples, stages and what is not identifiable."""
    lines = [] if "model" not in d else [f"### ukc {key}: the model", "", *_model_section(d["model"])]
    starts = ", ".join(f"{s['start']}: {s['loss']:.6g}" for s in d["starts"])
    last = d["starts"][-1]
    if d["same_loss"] and last.get("agrees"):  # the grown model's starts: until one agrees with an earlier one
        first = next(s for s in d["starts"] if abs(s["loss"] - last["loss"]) <= 1e-3 * max(min(s["loss"], last["loss"]), 1e-12))
        verdict = f"two starts reached the same loss ({first['start']} and {last['start']})"
    elif d["same_loss"]:
        verdict = "both starts reached the same loss"
    else:
        verdict = (
            f"**the starts did NOT reach the same loss (no two of the {len(d['starts'])} agree): a local minimum "
            "is possible; the lowest is reported**"
        )
    lines += [
        f"### ukc {key}",
        "",
        f"- final loss {d['loss']:.6g} after {d['iterations']} iterations; starts: {starts}; {verdict}.",
        f"- w_T: {d['wake']['source']}"
        + (f", {d['wake'].get('used', 0)} samples used" if "used" in d["wake"] else "")
        + "".join(f"; left out: {v} ({k})" for k, v in d["wake"].get("excluded", {}).items())
        + (f"; **{d['wake']['held']}**" if d["wake"].get("held") else ""),
        "- samples per component: "
        + ", ".join(f"{k} {v['used']} used, {v['not_measured']} not measured" for k, v in d["counts"].items())
        + "".join(f"; {v} {k}" for k, v in d["excluded"].items()),
        f"- {d['identifiable']} of {d['parameters']} values identifiable (standard error < 5 % of max(|value|, 0.05)).",
        "",
        "| stage | loss | iterations | directions |",
        "|---|---|---|---|",
    ]
    for s in d["stages"][0]["stages"]:
        lines.append(f"| {s['stage']} | {s['loss']:.6g} | {s['iterations']} | {s['free']} |")
    reasons = {}
    for name, why in d["not_identifiable"].items():
        kind = (
            why.split(":")[0] if why.startswith("no data") else "standard error too large" if why.startswith("standard") else why
        )
        reasons.setdefault(kind, []).append(name)
    lines += ["", "Not identifiable from this campaign (by reason):", ""]
    for kind, names in reasons.items():
        shown = ", ".join(names[:12]) + (f", ... ({len(names)} in all)" if len(names) > 12 else "")
        lines.append(f"- {kind}: {shown}")
    lines.append("")
    return lines


def _markdown(doc, fit, *, campaign_name, ship_name):
    lines = [
        f"# Calibration report: {campaign_name}",
        "",
        f"Ship `{ship_name}`, torque model ({fit.torque_model}), schedule `{doc['fit']['schedule']}`, "
        f"{doc['n_samples']} samples, {fit.seconds:.1f} s. Fitted coefficients: `{doc['coefficients']}`.",
        "",
    ]
    if doc.get("verdicts"):
        lines += ["## Verdict per component", "", *verdict_lines(doc["verdicts"], _UNITS), ""]
    lines += [
        "## How well the model predicts",
        "",
        "Per component in the frame it was measured in: the coefficient of determination of the prediction,",
        "1 - SSE/SST (1 exact, 0 no better than the measurements' mean, below 0 worse), the rms error over the",
        "measurements' rms, and the rms error; beside them the paper's trend line (Tables 2 and 3)",
        "F_mod = slope F_meas + intercept and its R^2, which does not see a wrong amplitude. Over the fitting",
        "samples and over the held-out tests (out of sample).",
        "",
        *statistics_table(
            doc,
            [("all", "fit", doc["components"]), ("all", "held out", doc["heldout"])]
            + [
                (key, split, d[key])
                for key in doc["per_ukc"]
                for split, d in (("fit", doc["per_ukc"]), ("held out", doc["heldout_per_ukc"]))
            ]
            + [(f"all, {t} tests", "held out", st) for t, st in doc.get("heldout_by_test_type", {}).items()],
        ),
    ]
    lines += ["", "## Starts, stages and identifiability", ""]
    for key, d in doc["fit"]["ukc"].items():
        lines += _ukc_section(key, d)
    lines += [
        "## Figures",
        "",
        "![modelled vs measured](scatter.png)",
        "",
        "![fitted tables](tables.png)",
        "",
        "![residuals](residuals.png)",
        "",
    ]
    return "\n".join(lines)


def statistics_table(doc, blocks) -> list:
    """The markdown table of statistics ``blocks`` ((ukc, split, {component: marked stats}), ...)."""
    lines = [
        "| ukc | split | component | 1 - SSE/SST | nrms | rmse | n | trend slope | trend intercept | trend R^2 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for ukc, split, stats in blocks:
        for k, s in stats.items():
            if not s.get("measured", True):
                lines.append(f"| {ukc} | {split} | {k} | not measured | | | {s['n']} | | | |")
                continue
            cells = (ukc, split, k, f"{s['cod']:.4f}", f"{s['nrmse']:.4f}", f"{s['rmse']:.4g}", s["n"])
            cells += (f"{s['slope']:.4f}", f"{s['intercept']:.4g}", f"{s['trend_r2']:.4f}")
            lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return lines


def write_fit_report(fit, campaign: Campaign, ship, out_dir, *, truth=None) -> list:
    """Write coefficients.json, report.json, report.md, scatter.png, tables.png, residuals.png to ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    coef = save_coefficients(out / "coefficients.json", fit.coefficients, torque_model=fit.torque_model)
    doc = report_dict(fit, coefficients_file=coef.name, campaign=campaign, ship=ship)
    (out / "report.json").write_text(json.dumps(doc, indent=1))
    fit_scatter(fit, campaign).savefig(out / "scatter.png", dpi=110)
    fit_tables(fit, truth=truth).savefig(out / "tables.png", dpi=110)
    fit_residuals(fit, campaign, ship).savefig(out / "residuals.png", dpi=110)
    md = _markdown(doc, fit, campaign_name=Path(campaign.source).name or "campaign", ship_name=ship.name)
    (out / "report.md").write_text(md)
    return [coef, out / "report.json", out / "report.md", out / "scatter.png", out / "tables.png", out / "residuals.png"]
