"""``rudderjax predict``: the model's forces at every sample of a campaign, next to the measured ones.

Writes ``prediction.csv`` (the campaign's columns, the measured forces in both frames, F_X, F_Y, F_T, F_N,
F_Q, where a sample's pair is measured the other frame's pair turned from it, then the model's in both
frames, ``F_X_model``, ``F_Y_model``, ``F_T_model``, ``F_N_model``, ``F_Q_model``, and ``frame``, the frame
each sample was measured in) and ``report.json`` with the statistics block of the fit report
(``components`` -> each measured component in its measured frame -> cod, nrmse, rmse, n, slope,
intercept, trend_r2, measured; a component not measured is ``{"measured": false, "n": 0}``), the same of
the pair turned into the other frame (``other_frame``), per ukc and per test type, and the verdict per
component (``verdicts``). This is how a fit is checked on tests it never saw.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..calibration.statistics import component_statistics
from ..campaign import COMPONENTS, Campaign, reframed, to_rudder_frame
from ..model import evaluate, select_coefficients
from .fit_report import by_test_type, json_safe, marked, ukc_key
from .verdicts import component_verdicts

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


def _both_frames(campaign: Campaign, pred):
    """(the model in both frames, {name: N}; the measurements in both frames, {name: N}; the campaign with
    every whole pair turned into the other frame, or None where no pair is whole)."""
    T, N = to_rudder_frame(campaign.delta, pred[0], pred[1])
    model = {"F_X": pred[0], "F_Y": pred[1], "F_T": T, "F_N": N, "F_Q": pred[2]}
    rows = campaign.rows()
    whole = np.isfinite(rows[0]) & np.isfinite(rows[1])
    measured = {k: np.asarray(getattr(campaign, k), float).copy() for k in COMPONENTS}
    other = None
    if whole.any():
        other_frame = np.where(campaign.frame == "rudder", "ship", "rudder")
        turned = reframed(campaign.select(whole), "ship")
        turned = reframed(turned, "rudder", other_frame[whole] == "rudder")
        for k in COMPONENTS[:4]:
            measured[k][whole] = np.where(np.isfinite(measured[k][whole]), measured[k][whole], getattr(turned, k))
        other = turned, whole
    return model, measured, other


def write_prediction(ship, campaign: Campaign, coefficients, out_dir, *, torque_model: str = "5.3"):
    """Write ``prediction.csv`` and ``report.json`` into ``out_dir``; returns (files, report dict)."""
    out = Path(out_dir)
    ship_rows = predict_campaign(ship, campaign, coefficients, torque_model=torque_model)
    model, measured, other = _both_frames(campaign, ship_rows)
    rudder = campaign.frame == "rudder"
    pred = np.stack([np.where(rudder, model["F_T"], model["F_X"]), np.where(rudder, model["F_N"], model["F_Y"]), model["F_Q"]])

    def stats(mask):
        return marked(component_statistics(pred, campaign, mask))

    every = np.ones(len(campaign), bool)
    doc = {
        "campaign": str(campaign.source),
        "ship": ship.name,
        "torque_model": torque_model,
        "n_samples": len(campaign),
        "components": stats(every),
        "per_ukc": {ukc_key(u): stats(campaign.ukc == u) for u in np.unique(campaign.ukc)},
        "by_test_type": by_test_type(pred, campaign, every),
        "verdicts": component_verdicts(stats(every), campaign, pred, ship, basis="campaign (the fit did not see it)"),
        "coefficient_sets": {ukc_key(u): coefficients.how(float(u)) for u in np.unique(campaign.ukc)}
        if hasattr(coefficients, "how")
        else {},
    }
    if other is not None:  # the other frame's statistics: the pairs turned, the model turned alike
        turned, whole = other
        t_rudder = turned.frame == "rudder"
        t_pred = np.stack(
            [
                np.where(t_rudder, model["F_T"][whole], model["F_X"][whole]),
                np.where(t_rudder, model["F_N"][whole], model["F_Y"][whole]),
                model["F_Q"][whole],
            ]
        )
        doc["other_frame"] = {
            k: v for k, v in marked(component_statistics(t_pred, turned, np.ones(len(turned), bool))).items() if k != "F_Q"
        }
    (out / "report.json").write_text(json.dumps(json_safe(doc), indent=1))
    with (out / "prediction.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["test_id", "ukc", "u", "v", "r", "n", "delta", "frame", *COMPONENTS, *(f"{k}_model" for k in COMPONENTS)])
        for i in range(len(campaign)):
            meas = ["" if not np.isfinite(measured[k][i]) else f"{measured[k][i]:.10g}" for k in COMPONENTS]
            row = [campaign.test_id[i], *(f"{getattr(campaign, k)[i]:.10g}" for k in ("ukc", "u", "v", "r", "n", "delta"))]
            w.writerow([*row, campaign.frame[i], *meas, *(f"{model[k][i]:.10g}" for k in COMPONENTS)])
    return [out / "prediction.csv", out / "report.json"], doc
