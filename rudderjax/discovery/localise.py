"""Where model and measurement disagree: the held-out gap, the noise level, residuals by bin."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..campaign import FORCES, Campaign
from ..kinematics import quadrant
from ..ship import Ship

__all__ = ["gap", "noise_gap", "localise", "unexplained"]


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


def unexplained(pred, sub: Campaign, ship: Ship, *, factor: float = 5.0, min_share: float = 0.05):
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
