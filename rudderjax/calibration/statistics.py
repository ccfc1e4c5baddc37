"""Held-out splits by test and the paper's regression statistics (Tables 2 and 3)."""

from __future__ import annotations

import hashlib

import numpy as np

from ..campaign import Campaign

__all__ = ["heldout_mask", "regression_stats"]


def _hash(seed, tid):
    return int(hashlib.sha256(f"{seed}:{tid}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF


def heldout_mask(campaign: Campaign, fraction: float = 0.2, seed: int = 0, *, by_type: bool = False) -> np.ndarray:
    """Samples of the held-out tests, whole tests only.

    A test is held out when the hash of (seed, test_id) falls below ``fraction``. With ``by_type``,
    the split is stratified instead: within each test type (and ukc), the ceil(fraction x count)
    tests with the lowest hashes are held out, so that every kind of test is represented.
    """
    out = np.zeros(len(campaign), bool)
    if not by_type:
        for tid in np.unique(campaign.test_id):
            if _hash(seed, tid) < fraction:
                out[campaign.test_id == tid] = True
        return out
    keys = {}
    for tid, tt, u in zip(campaign.test_id, campaign.test_type, campaign.ukc):
        keys.setdefault((tt, float(u)), set()).add(tid)
    for tids in keys.values():
        tids = sorted(tids, key=lambda t: _hash(seed, t))
        n_out = min(int(np.ceil(fraction * len(tids))), len(tids) - 1) if fraction > 0 else 0  # a type's only test is fitted
        for tid in tids[:n_out]:
            out[campaign.test_id == tid] = True
    return out


def regression_stats(modelled, measured) -> dict:
    """The paper's Tables 2/3: the trend line F_mod = slope F_meas + intercept, its R^2, and the rmse."""
    x, y = np.asarray(measured, float), np.asarray(modelled, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2 or np.ptp(x) == 0:
        return {"slope": float("nan"), "intercept": float("nan"), "r2": float("nan"), "rmse": float("nan"), "n": int(x.size)}
    slope, intercept = np.polyfit(x, y, 1)
    r = np.corrcoef(x, y)[0, 1]
    return {
        "slope": float(slope),
        "intercept": float(intercept),
        "r2": float(r * r),
        "rmse": float(np.sqrt(np.mean((y - x) ** 2))),
        "n": int(x.size),
    }
