"""The files of ``rudderjax plan``: plan.csv, report.json, report.md and se_ratio.png."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["PLAN_FILES", "write_plan_report", "se_ratio_figure"]

PLAN_FILES = ("plan.csv", "report.json", "report.md", "se_ratio.png")


def _json(x):
    if isinstance(x, dict):
        return {str(k): _json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


def write_plan_report(result, ship_name: str, folder, *, history: str = "") -> list:
    """Write the plan and its report into ``folder``; returns the paths."""
    from ..planning.plan import write_plan

    folder = Path(folder)
    write_plan(folder / "plan.csv", result.tests)
    doc = {"ship": ship_name, "history": history, "ukc": {f"{u:g}": r for u, r in result.report.items()}}
    (folder / "report.json").write_text(json.dumps(_json(doc), indent=1))
    (folder / "report.md").write_text(_markdown(doc))
    _plot(result, folder / "se_ratio.png")
    return [folder / f for f in PLAN_FILES]


def _repeats(r) -> str:
    if not r["repeats"]:
        return "not allowed"
    n = r.get("max_runs")
    return "allowed" if n is None else f"allowed, at most {n} run{'s' if n != 1 else ''} of a test"


def _markdown(doc) -> str:
    out = [f"# Test plan for {doc['ship']}", "", f"`{doc['history']}`" if doc["history"] else "", ""]
    for u, r in doc["ukc"].items():
        p, rnd, st, cert = r["plan"], r["random"], r["stratified"], r["certificate"]
        n = r["noise_newtons"]
        out += [
            f"## ukc {u}: {r['tests']} tests (cost {r['cost']:g} of {r['budget']:g}) from the {r['pool']} pool, "
            f"criterion {r['criterion']}" + (f" on {', '.join(r['targets'])}" if r["targets"] else ""),
            "",
            f"Noise: F_X {n['F_X']:.4g} N, F_Y {n['F_Y']:.4g} N, F_Q {n['F_Q']:.4g} N m (the same for every programme "
            f"below). Repeats {_repeats(r)} ({r['repeated_runs']} repeated runs); "
            f"robust over {r['robust']} prior draws; {r['exchanges']} tests replaced in {r['exchange_passes']} exchange passes.",
            "",
            f"Predicted standard errors over the {p['reference_identifiable']} values the full programme "
            f"({r['full_programme']['tests']} tests) identifies, as a ratio to the full programme's:",
            "",
            "| programme | tests | median | p90 | worst | still identifiable |",
            "|---|---|---|---|---|---|",
            f"| this plan | {p['tests']} | {p['se_ratio_median']:.3f} | {p['se_ratio_p90']:.3f} | {p['se_ratio_worst']:.3g} "
            f"| {p['identifiable']} of {p['reference_identifiable']} |",
            f"| random (median of {rnd['programmes']}) | {p['tests']} | {_f(rnd['median_of_medians'])} | {_f(rnd['median_p90'])} "
            f"| | {_f(rnd['median_identifiable'], '.0f')} |",
            f"| stratified, paper-like | {st['tests']} | {st['se_ratio_median']:.3f} | {st['se_ratio_p90']:.3f} "
            f"| {st['se_ratio_worst']:.3g} | {st['identifiable']} |",
            "",
            f"Certificate: the relaxed (continuous) design's bound on any plan of this budget is {cert['bound']:.5g} against "
            f"the plan's {cert['plan']:.5g}: efficiency **{cert['efficiency']:.3f}** (1 = optimal).",
            "",
            "Tests per type: " + ", ".join(f"{k} {v}" for k, v in r["per_test_type"].items()),
            "",
            "These are linearised predictions at the prior; `rudderjax plan verify` checks them with fits.",
            "",
        ]
    return "\n".join(out)


def _f(x, fmt=".3f"):
    return "n/a" if x is None else format(x, fmt)


def _plot(result, path) -> None:
    fig = se_ratio_figure(result)
    fig.savefig(path, dpi=120)


def se_ratio_figure(result):
    """The predicted standard errors against the number of tests (a ``matplotlib.figure.Figure``)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    for u, r in result.report.items():
        k = [q["tests"] for q in r["path"]]
        ax.plot(k, [q["median"] for q in r["path"]], label=f"plan, median (ukc {u:g})")
        ax.plot(k, [q["p90"] for q in r["path"]], "--", label=f"plan, p90 (ukc {u:g})")
        if r["random"]["programmes"]:
            ax.plot([r["tests"]], [r["random"]["median_of_medians"]], "o", label=f"random, median (ukc {u:g})")
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("tests chosen (greedy order)")
    ax.set_ylabel("standard error / full programme's")
    ax.set_title("Predicted standard errors against the budget")
    ax.legend(fontsize=8)
    return fig
