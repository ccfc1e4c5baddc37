"""The discovery report: report.json, report.md and the residual maps of each step."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..campaign import FORCES
from ..discovery import DiscoveryReport
from ..ship import Ship

__all__ = ["residual_maps", "write_discovery_report"]


def residual_maps(report: DiscoveryReport, ship: Ship) -> Figure:
    """RMS normalised residual over eps* x delta, per component, after each step of the workflow."""
    maps, sub = report.maps, report.samples
    eps = np.rad2deg(np.arctan2(sub.u, 0.7 * np.pi * sub.n * float(ship.propeller.D_P)))
    e_edges, d_edges = np.arange(-180, 181, 30.0), np.arange(-40, 41, 10.0)
    fig = Figure(figsize=(12, 2.8 * len(maps)))
    axes = fig.subplots(len(maps), 3, squeeze=False)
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
    return fig


def write_discovery_report(report: DiscoveryReport, ship: Ship, out_dir) -> list:
    """Write report.json, report.md and residual_maps.png (the residual maps before and after each step)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = report.to_json()
    (out / "report.json").write_text(json.dumps(doc, indent=1, default=float))
    residual_maps(report, ship).savefig(out / "residual_maps.png", dpi=100)
    (out / "report.md").write_text(_markdown(doc))
    return [out / "report.json", out / "report.md", out / "residual_maps.png"]


def _markdown(report: dict) -> str:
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
    return "\n".join(lines)
