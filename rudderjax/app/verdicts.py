"""The verdict on each measured component of a prediction: explained or not, against the floor the
campaign's own noise allows, and where the misfit lies (report.md's first section)."""

from __future__ import annotations

import numpy as np

from ..calibration.statistics import ROW_OF, noise_error
from ..campaign import Campaign
from ..discovery.localise import localise

__all__ = ["EXPLAINED_COD", "NOISE_RATIO", "component_verdicts", "verdict_lines"]

EXPLAINED_COD = 0.9
"""1 - SSE/SST of the prediction at or above which a component counts as explained (with a systematic misfit
where the error is above the noise)."""
NOISE_RATIO = 2.0
"""A prediction's mean squared error up to this multiple of the noise variance is explained to the noise."""


def component_verdicts(stats: dict, campaign: Campaign, pred, ship, *, basis: str, mask=None) -> dict:
    """Per measured component of ``stats`` (:func:`rudderjax.calibration.component_statistics`, marked):
    its verdict, the noise (:func:`rudderjax.calibration.statistics.noise_error`), the 1 - SSE/SST the noise
    allows, and the bin that holds most of its squared error (:func:`rudderjax.discovery.localise`).

    ``pred``: the model's rows (3 x samples, measured frames) at every sample of ``campaign``; ``mask``: the
    samples the statistics are of (default all; the noise comes from every sample); ``basis``: what the
    statistics are ("held-out tests", "fitting samples", ...).
    """
    mask = np.ones(len(campaign), bool) if mask is None else np.asarray(mask, bool)
    sub = campaign.select(mask)
    bins = localise(np.asarray(pred)[:, mask], sub, ship, top=50) if len(sub) > 1 else []
    out = {}
    for k, s in stats.items():
        if not s.get("measured"):
            continue
        error, sigma, triples = noise_error(campaign, k)
        floor = 1.0 - error
        ratio = s["rmse"] ** 2 / sigma**2 if triples and sigma > 0 else float("nan")
        if np.isfinite(ratio) and ratio <= NOISE_RATIO:
            verdict = "explained to the noise"
        elif s["cod"] >= EXPLAINED_COD:
            verdict = "explained, with a misfit above the noise" if np.isfinite(ratio) else "explained"
        else:
            verdict = "not explained"
        name = sub.row_names[ROW_OF[k]]
        own = [b for b in bins if b["component"] == name and b["share"] < 0.999]
        where = max(own, key=lambda b: b["share"] * b["mean_square"]) if own else None
        out[k] = {
            "verdict": verdict,
            "basis": basis,
            "cod": s["cod"],
            "noise_sd": sigma,
            "noise_triples": triples,
            "noise_allows_cod": floor,
            "error_over_noise": ratio,
            **({"where": where["bin"], "where_share": where["share"]} if where else {}),
        }
    return out


def verdict_lines(verdicts: dict, units: dict) -> list:
    """One markdown line per component of :func:`component_verdicts`."""
    lines = []
    for k, v in verdicts.items():
        noise = (
            f"the noise allows {v['noise_allows_cod']:.3f} (sigma about {v['noise_sd']:.3g} {units.get(k, '')} from "
            f"{v['noise_triples']} neighbouring-sample triples; error {v['error_over_noise']:.3g} x the noise variance)"
            if v["noise_triples"]
            else "no noise estimate (no sweep of three samples or repeat)"
        )
        where = (
            f"; the misfit lies mostly at {v['where']} ({100 * v['where_share']:.0f} % of its squared error)"
            if "where" in v and v["verdict"] != "explained to the noise"
            else ""
        )
        lines.append(f"- **{k}: {v['verdict']}**: 1 - SSE/SST {v['cod']:.4f} on the {v['basis']}; {noise}{where}.")
    return lines
