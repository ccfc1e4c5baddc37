"""``rudderjax predict``: the model's forces at every sample of a campaign, next to the measured ones.

Writes ``prediction.csv`` (the campaign's columns, then ``F_X_model``, ``F_Y_model``, ``F_Q_model``) and
``report.json`` with the statistics block of the fit report (``components`` -> F_X, F_Y, F_Q -> slope,
intercept, r2, rmse, n, measured; a component not measured is ``{"measured": false, "n": 0}``), per ukc
as well. This is how a fit is checked on tests it never saw.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..calibration import regression_stats
from ..campaign import FORCES, Campaign
from ..model import evaluate, select_coefficients
from .fit_report import marked, ukc_key

__all__ = ["PREDICT_FILES", "predict_campaign", "write_prediction"]

PREDICT_FILES = ("prediction.csv", "report.json")


def predict_campaign(ship, campaign: Campaign, coefficients, *, torque_model: str = "5.3") -> np.ndarray:
    """(F_X, F_Y, F_Q) of the model at every sample (3 x N) [N, N, N m], each ukc with its set
    (:meth:`rudderjax.CoefficientsByUKC.at`: any ukc > 0)."""
    out = np.zeros((3, len(campaign)))
    for u in np.unique(campaign.ukc):
        m = campaign.ukc == u
        sub = campaign.select(m)
        c = select_coefficients(coefficients, float(u)) if hasattr(coefficients, "ukc") else coefficients
        f = evaluate(
            ship,
            c,
            *(jnp.asarray(x, float) for x in (sub.u, sub.v, sub.r, sub.n, np.deg2rad(sub.delta))),
            torque_model=torque_model,
        )
        out[:, m] = np.stack([np.asarray(f.F_X), np.asarray(f.F_Y), np.asarray(f.F_Q)])
    return out


def write_prediction(ship, campaign: Campaign, coefficients, out_dir, *, torque_model: str = "5.3"):
    """Write ``prediction.csv`` and ``report.json`` into ``out_dir``; returns (files, report dict)."""
    out = Path(out_dir)
    pred = predict_campaign(ship, campaign, coefficients, torque_model=torque_model)

    def stats(mask):
        return marked({k: regression_stats(pred[i][mask], getattr(campaign, k)[mask]) for i, k in enumerate(FORCES)})

    doc = {
        "campaign": str(campaign.source),
        "ship": ship.name,
        "torque_model": torque_model,
        "n_samples": len(campaign),
        "components": stats(np.ones(len(campaign), bool)),
        "per_ukc": {ukc_key(u): stats(campaign.ukc == u) for u in np.unique(campaign.ukc)},
        "coefficient_sets": {ukc_key(u): coefficients.how(float(u)) for u in np.unique(campaign.ukc)}
        if hasattr(coefficients, "how")
        else {},
    }
    (out / "report.json").write_text(json.dumps(doc, indent=1))
    with (out / "prediction.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["test_id", "ukc", "u", "v", "r", "n", "delta", *FORCES, *(f"{k}_model" for k in FORCES)])
        for i in range(len(campaign)):
            meas = ["" if not np.isfinite(getattr(campaign, k)[i]) else f"{getattr(campaign, k)[i]:.10g}" for k in FORCES]
            row = [campaign.test_id[i], *(f"{getattr(campaign, k)[i]:.10g}" for k in ("ukc", "u", "v", "r", "n", "delta"))]
            w.writerow([*row, *meas, *(f"{pred[j][i]:.10g}" for j in range(3))])
    return [out / "prediction.csv", out / "report.json"], doc
