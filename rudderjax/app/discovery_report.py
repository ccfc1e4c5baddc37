"""The discovery report: report.json, report.md and the residual maps of each step."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..discovery import DiscoveryReport
from ..discovery.localise import LARGE_BIN
from ..discovery.workflow import OWN_SHARE, THRUST_PRIOR_REASON
from ..ship import Ship
from .fit_report import json_safe, marked, statistics_table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["report_dict", "residual_maps", "write_discovery_report"]


def report_dict(report: DiscoveryReport) -> dict:
    """The report as ``report.json`` holds it: every field but the maps and the samples, records as
    dicts (a step's ``not_named`` only where it was not named), NumPy scalars as numbers."""
    out = {}
    for key in (f.name for f in dataclasses.fields(report) if f.name not in ("maps", "samples")):
        value = getattr(report, key)
        if key in ("steps", "partial"):
            value = [_step_dict(s) for s in value]
        elif key == "rejected":
            value = [dataclasses.asdict(t) for t in value]
        elif key == "cv":
            value = {} if value is None else dataclasses.asdict(value)
        elif key in ("heldout_base", "heldout_final"):
            value = marked(value)
        out[key] = _plain(value)
    return json_safe(out)


def _step_dict(step) -> dict:
    d = dataclasses.asdict(step)
    if d["not_named"] is None:
        del d["not_named"]
    return d


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def residual_maps(report: DiscoveryReport, ship: Ship) -> Figure:
    """RMS normalised residual over eps* x delta, per component, after each step of the workflow: one
    colour scale per component for every step (so that before and after compare by colour), the
    quadrants labelled, a component not measured said so."""
    maps, sub = report.maps, report.samples
    eps = np.rad2deg(np.arctan2(sub.u, 0.7 * np.pi * sub.n * float(ship.propeller.D_P)))
    e_edges, d_edges = np.arange(-180, 181, 30.0), np.arange(-40, 41, 10.0)
    names = sub.row_names
    rms = np.full((len(maps), len(names), e_edges.size - 1, d_edges.size - 1), np.nan)
    measured = []
    for i, meas in enumerate(sub.rows()):
        ok = np.isfinite(meas)
        measured.append(bool(ok.any()))
        if not ok.any():
            continue
        sd = float(np.std(meas[ok])) or 1.0
        cnt, _, _ = np.histogram2d(eps, sub.delta, bins=(e_edges, d_edges), weights=ok.astype(float))
        for row, (_, pred) in enumerate(maps):
            res = np.where(ok, (pred[i] - np.where(ok, meas, 0.0)) / sd, 0.0)
            num, _, _ = np.histogram2d(eps, sub.delta, bins=(e_edges, d_edges), weights=res**2 * ok)
            rms[row, i] = np.sqrt(np.where(cnt > 0, num / np.maximum(cnt, 1), np.nan))
    from matplotlib.figure import Figure  # matplotlib only when a figure is drawn

    fig = Figure(figsize=(12, 2.8 * len(maps)), constrained_layout=True)
    axes = fig.subplots(len(maps), 3, squeeze=False)
    for i, k in enumerate(names):
        column = rms[:, i]
        vmax = max(0.05, float(np.nanmax(column))) if np.isfinite(column).any() else 0.05
        im = None
        for row, (label, _) in enumerate(maps):
            ax = axes[row, i]
            ax.set_title(f"after {label}: rms {k} residual / sd", fontsize=8)
            ax.set_xlabel("eps* [deg]", fontsize=7)
            ax.set_ylabel("delta [deg]", fontsize=7)
            ax.tick_params(labelsize=6)
            if not measured[i]:
                ax.text(0.5, 0.5, f"{k} not measured", ha="center", va="center", transform=ax.transAxes)
                ax.set(xlim=(-180, 180), ylim=(d_edges[0], d_edges[-1]))
                continue
            im = ax.pcolormesh(e_edges, d_edges, column[row].T, vmin=0, vmax=vmax)
            for x in (-90, 0, 90):
                ax.axvline(x, color="w", lw=0.6, ls="--")
            for x, q in ((-135, "Q3"), (-45, "Q4"), (45, "Q1"), (135, "Q2")):
                ax.text(
                    x,
                    d_edges[-1] - 2,
                    q,
                    ha="center",
                    va="top",
                    fontsize=7,
                    fontweight="bold",
                    bbox=dict(facecolor="white", alpha=0.8, edgecolor="none", pad=1),
                )
        if im is not None:
            fig.colorbar(im, ax=list(axes[:, i]), label="rms residual / sd")
    return fig


def write_discovery_report(report: DiscoveryReport, ship: Ship, out_dir) -> list:
    """Write report.json, report.md and residual_maps.png (the residual maps before and after each step)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = report_dict(report)
    (out / "report.json").write_text(json.dumps(doc, indent=1))
    residual_maps(report, ship).savefig(out / "residual_maps.png", dpi=100)
    (out / "report.md").write_text(_markdown(doc))
    return [out / "report.json", out / "report.md", out / "residual_maps.png"]


def _regions_table(rows, title) -> list:
    """Markdown lines of the systematic regions (:func:`rudderjax.discovery.localise.regions`), if any."""
    if not rows:
        return []
    out = [
        "",
        f"## {title}",
        "",
        "Runs of consecutive bins along an angle where the residual has one sign, kept where its tests agree in sign more "
        "often than chance allows (sign test over the tests, p < 0.001).",
        "",
        "| component | region | the model lies | mean residual / sd | tests of that sign | share | largest at |",
        "|---|---|---|---|---|---|---|",
    ]
    for x in rows[:8]:
        out.append(
            f"| {x['component']} | {x['where']} | {x['side']} | {x['mean']:+.2f} | {x['same_sign']} of {x['tests']} | "
            f"{x['share']:.0%} | {x['peak'].split(' in ', 1)[1]} |"
        )
    return out


def _markdown(report: dict) -> str:
    lines = [
        f"# Discrepancy report (ukc {report['ukc']:g})",
        "",
        f"Base model: plain model + {report['base'] or 'nothing'}; held-out gap {report['gap_base']:.4f} "
        "(pooled rms of (modelled - measured)/sd over the measured components).",
        "",
        "## How well the base and the final model predict the held-out tests",
        "",
        "Per component in the frame it was measured in: 1 - SSE/SST of the prediction, the rms error over the",
        "measurements' rms, the rms error, and the paper's trend line beside them (its R^2 does not see a wrong",
        "amplitude).",
        "",
        *statistics_table(None, [("", "base", report.get("heldout_base", {})), ("", "final", report.get("heldout_final", {}))]),
        "",
        "## Where the base model disagrees (share of each component's residual sum of squares)",
        "",
        "| component | bin | share | mean square | n |",
        "|---|---|---|---|---|",
    ]
    for x in report["localisation_base"][:12]:
        lines.append(f"| {x['component']} | {x['bin']} | {x['share']:.1%} | {x['mean_square']:.3g} | {x['n']} |")
    lines += _regions_table(report.get("regions_base", []), "Where the base model lies on one side of the measurements")
    lines += _steps_section(report)
    lines += _not_named_section(report)
    if report["rejected"]:
        lines += ["", "Cross-validated at the last step, none earning its place:", ""]
        for r in report["rejected"]:
            lines.append(f"- {r['effect']}: cross-validated error {r['cv_before']:.4g} -> {r['cv_after']:.4g}")
    lines += ["", f"Final model: plain + {report['final'] or 'nothing'}; held-out gap {report['gap_final']:.4f}.", ""]
    lines += _unexplained_section(report)
    lines += _written_section(report)
    if not report["unexplained"]:
        lines += [
            f"No bin's mean squared residual is above 5 x the noise level ({LARGE_BIN[1]:g} x in bins of {LARGE_BIN[0]} samples "
            "or more; the noise level is the median of the tests' own mean "
            "squares; with one sample per test that median is the model's error itself, so a misfit shared by "
            f"every test is not seen here: compare the held-out gap, {report['gap_final']:.4f})."
        ]
    lines += _regions_table(report.get("regions_final", []), "Where the final model lies on one side of the measurements")
    lines += ["", "![residual maps](residual_maps.png)", ""]
    return "\n".join(lines)


def _steps_section(report: dict) -> list:
    """The steps table and each named effect's where and ambiguity."""
    lines = []
    lines += [
        "",
        "## Steps",
        "",
        "Forward selection by 5-fold cross-validation by test on the fitting tests (an addition must lower the "
        "cross-validated error by 5 % and consistently over the tests, a signed-rank score of at least 1); the held-out gap "
        "is measured on the tests left out of the whole selection.",
        "",
        "| step | effect | score statistic (df) | normal score | cross-validated error | gap before | gap after |",
        "|---|---|---|---|---|---|---|",
    ]
    for i, s in enumerate(report["steps"], 1):
        stat = f"{s['statistic']:.4g} ({s['df']})"
        cvs = f"{s['cv_before']:.4g} -> {s['cv_after']:.4g}"
        cells = (i, s["effect"], stat, f"{s['z']:.1f}", cvs, f"{s['gap_before']:.4f}", f"{s['gap_after']:.4f}")
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    for s in report["steps"]:
        lines += ["", f"- **{s['effect']}** ({s['section']}): {s['where']}."]
        if s.get("ambiguous_with"):
            lines += [
                f"  Ambiguous between {s['effect']} and {', '.join(s['ambiguous_with'])}: both lower the "
                "cross-validated error and the data do not tell them apart (paired z < 2)."
            ]
    return lines


def _not_named_section(report: dict) -> list:
    """The additions not named, by reason."""
    lines = []
    cv = report.get("cv", {})
    within = [s for s in report.get("partial", []) if s.get("not_named") == "within the noise"]
    if within:
        lines += [
            "",
            f"Not named: {', '.join(s['effect'] for s in within)}: the base model's cross-validated error "
            f"({cv['base']:.4g}) is within 25 % of the noise floor ({cv['floor']:.4g}); nothing to explain.",
        ]
    for kind in ("a partial explanation", "not confirmed by the held-out tests"):
        part = [s for s in report.get("partial", []) if s.get("not_named") == kind]
        names = ", ".join(s["effect"] for s in part)
        if part and kind == "a partial explanation":
            lines += [
                "",
                f"Not named: {names} lowered the cross-validated error {cv['base']:.4g} -> {cv['grown']:.4g} "
                f"but closed only {cv['closed']:.0%} of its excess over the noise floor ({cv['floor']:.4g}); "
                "a partial explanation of a disagreement no library effect describes.",
            ]
        elif part:
            gaps = ", ".join(f"{s['effect']} (gap {s['gap_before']:.4f} -> {s['gap_after']:.4f})" for s in part)
            lines += ["", f"Not named, not confirmed by the held-out tests (the gap did not shrink by 5 %): {gaps}."]
    unconfirmed = [s["effect"] for s in report.get("partial", []) if s.get("not_named") == THRUST_PRIOR_REASON]
    if unconfirmed:
        lines += [
            "",
            f"Not named: {', '.join(unconfirmed)}: selected with the thrust-identified w_T knots held at the "
            "thrust's values, not with them fitted within the thrust's information (their standard errors); "
            "the forces saw the thrust fit's error, not a missing effect.",
        ]
    return lines


def _written_section(report: dict) -> list:
    """What the term search writes for each unexplained component (report.json "written")."""
    rows = report.get("written") or []
    if not rows:
        return []
    lines = ["", "## Terms the library lacks (the term search on the final model's residual)", ""]
    for w in rows:
        if not w["terms"]:
            best = w["ranking"][0][0] if w["ranking"] else "none"
            lines.append(f"- {w['component']}: no written term passes (best single: {best}).")
            continue
        terms = " ".join(f'--term "{t}"' for t in w["terms"])
        stability = ", ".join(f"{f:.0%}" for f in w["frequency"])
        lines.append(
            f"- {w['component']}: {w['formula']}; cross-validated error of the residual {w['cv_before']:.4g} -> "
            f"{w['cv_after']:.4g}; chosen in {stability} of the bootstrap resamples of the tests. To refit it inside the "
            f"model: `rudderjax fit CAMPAIGN {terms}`."
        )
        for t, same in zip(w["terms"], w["ambiguous"]):
            if same:
                lines.append(f"  - {t} cannot be told apart from: {', '.join(same[:6])}" + (" ..." if len(same) > 6 else ""))
    return lines


def _unexplained_section(report: dict) -> list:
    """What the final model leaves unexplained, and the attribution between components."""
    lines = []
    if report["unexplained"]:
        lines += ["## Unexplained (no library effect helps)", ""]
        lines += [
            f"- {u['where']}: the component as a whole is not explained (cross-validated 1 - SSE/SST {u['cv_r2']:.2f}); "
            f"the model lies {u['side']} the measurements here ({u['share']:.0%} of its residual sum of squares, "
            f"largest at {u['peak'].split(' in ', 1)[1]})"
            if "side" in u
            else f"- {u['where']}: the component as a whole is not explained (cross-validated 1 - SSE/SST {u['cv_r2']:.2f}); "
            f"its residual's largest mean square in this bin ({u['share']:.0%} of it)"
            if "cv_r2" in u
            else f"- {u['where']}: {u['share']:.0%} of the residual, {u['mean_square_over_noise']:.1f} x the noise level"
            for u in report["unexplained"]
        ]
    att = report.get("attribution") or {}
    if att.get("collateral"):
        by_alone = [k for k in att["collateral"] if att["removed_alone"][k] >= OWN_SHARE]
        shares = "; ".join(f"{k} {v:.0%}" for k, v in att["removed_alone"].items())
        if by_alone:
            lines += [
                "",
                f"Not reported as unexplained: {', '.join(by_alone)}, whose misfit follows "
                f"{' and '.join(att['own'])}'s: refitting the final model to one component alone removes this share "
                f"of its mean squared residual ({shares}); at least {OWN_SHARE:.0%} means the joint fit traded the "
                "component against the others through the coefficients they share.",
            ]
        without = att.get("removed_without", {})
        for j in [k for k in att["collateral"] if k not in by_alone]:
            k = next(k for k, d in without.items() if d.get(j, 0.0) >= OWN_SHARE)
            lines += [
                "",
                f"Not reported as unexplained: {j}, whose misfit follows {k}'s: refitting {j} alone removes only "
                f"{att['removed_alone'][j]:.0%} of its mean squared residual, but refitting without {k} removes "
                f"{without[k][j]:.0%} of its excess over its noise level (over 100 %: below the level, a median over "
                f"the tests), while refitting without {j} removes {without[j][k]:.0%} of {k}'s.",
            ]
    elif att and not att["own"]:
        lines += [
            "",
            "Each unexplained component fits alone (refitting the final model to one component removes at "
            f"least {OWN_SHARE:.0%} of its mean squared residual): one set of coefficients cannot fit them "
            "together.",
        ]
    return lines
