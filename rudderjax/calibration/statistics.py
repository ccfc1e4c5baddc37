"""Held-out splits by test and the prediction's statistics: the coefficient of determination of the
prediction (1 - SSE/SST) and the normalised rms first, the paper's trend line (Tables 2 and 3) beside them."""

from __future__ import annotations

import hashlib

import numpy as np

from ..campaign import Campaign

__all__ = ["heldout_mask", "regression_stats", "component_statistics", "ROW_OF"]

ROW_OF = {"F_X": 0, "F_T": 0, "F_Y": 1, "F_N": 1, "F_Q": 2}  # the fit's row (Campaign.rows) of each measured component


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
    """How well ``modelled`` predicts ``measured``.

    Returns:
        {"cod", "nrmse", "rmse", "n", "slope", "intercept", "trend_r2"}: cod, the coefficient of
        determination of the prediction, 1 - SSE/SST (SST about the measurements' mean: 1 is exact, 0 no
        better than the mean, below 0 worse); nrmse, the rms error over the measurements' rms; rmse in
        the component's unit; the samples n; and the paper's trend line (Tables 2/3) F_mod = slope F_meas
        + intercept with its R^2, which hides a wrong amplitude (a slope of 2.6 can have R^2 0.8).
    """
    x, y = np.asarray(measured, float), np.asarray(modelled, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    nan = float("nan")
    if x.size < 2 or np.ptp(x) == 0:
        return {"cod": nan, "nrmse": nan, "rmse": nan, "n": int(x.size), "slope": nan, "intercept": nan, "trend_r2": nan}
    slope, intercept = np.polyfit(x, y, 1)
    r = np.corrcoef(x, y)[0, 1]
    sse = float(np.sum((y - x) ** 2))
    return {
        "cod": 1.0 - sse / float(np.sum((x - x.mean()) ** 2)),
        "nrmse": float(np.sqrt(sse / np.sum(x * x))),
        "rmse": float(np.sqrt(sse / x.size)),
        "n": int(x.size),
        "slope": float(slope),
        "intercept": float(intercept),
        "trend_r2": float(r * r),
    }


def component_statistics(predicted, campaign: Campaign, mask) -> dict:
    """:func:`regression_stats` of every measured component of ``campaign`` (the names of its
    :meth:`~rudderjax.Campaign.counts`: F_X, F_Y or F_T, F_N or both pairs, and F_Q) on the samples in
    ``mask``; ``predicted`` holds the model's rows (3 x samples), each sample's pair in its measured frame."""
    mask = np.asarray(mask, bool)
    out = {}
    for k in campaign.counts():
        m = mask & campaign.measured(k)
        out[k] = regression_stats(np.asarray(predicted)[ROW_OF[k]][m], getattr(campaign, k)[m])
    return out


def _triples(keys, x):
    """(i, j, k, a) of consecutive sample triples along x within each group of equal ``keys`` (a sweep): the
    middle sample j between i and k, with the line through i and k giving a y_i + (1 - a) y_k at x_j."""
    out = []
    order = np.lexsort((x, keys))
    k_sorted, x_sorted = keys[order], x[order]
    for start in np.flatnonzero(np.r_[True, k_sorted[1:] != k_sorted[:-1]]):
        stop = start + int(np.sum(k_sorted[start:] == k_sorted[start]))
        idx, xs = order[start:stop], x_sorted[start:stop]
        for m in range(1, idx.size - 1):
            span = xs[m + 1] - xs[m - 1]
            if span > 0:
                out.append((idx[m - 1], idx[m], idx[m + 1], (xs[m + 1] - xs[m]) / span))
    return out


def noise_sd(campaign: Campaign, component: str) -> tuple[float, int]:
    """The measurement noise of ``component`` [its unit] that the campaign itself shows, and the number of
    sample triples it rests on (0: no estimate, NaN).

    From neighbouring samples: along every sweep (the samples at one ukc that share every operating
    variable but one of u, v, r, n, delta), each sample's departure e from the straight line through its
    two neighbours has variance sigma^2 (1 + a^2 + (1 - a)^2) for noise alone (a, the interpolation
    weight); the estimate is the median of e^2 / (1 + a^2 + (1 - a)^2) over 0.455 (the median of chi^2
    with one degree of freedom), so a few triples across a stall or a kink do not lift it. Repeated
    samples (the same point twice) enter as triples with a = 1/2 at zero spacing. The curvature of a
    sweep still enters: the estimate is an upper bound on the noise where the sweeps are coarse.
    """
    y = getattr(campaign, component)
    ok = np.isfinite(y)
    if not ok.any():
        return float("nan"), 0
    var = np.stack([campaign.u, campaign.v, campaign.r, campaign.n, campaign.delta, campaign.ukc])[:, ok]
    y = y[ok]
    scale = np.maximum(np.abs(var).max(axis=1, keepdims=True), 1e-12)
    rounded = np.round(var / scale, 6)
    terms = []
    for j in range(5):  # the sweep variable; the others (and ukc) fix the sweep
        others = np.delete(rounded, j, axis=0)
        keys = np.unique(others.T, axis=0, return_inverse=True)[1].ravel()
        for i, m, k, a in _triples(keys, rounded[j]):
            terms.append((y[m] - a * y[i] - (1 - a) * y[k]) ** 2 / (1 + a * a + (1 - a) ** 2))
    # repeats: samples at one point, each pair's half squared difference
    point = np.unique(rounded.T, axis=0, return_inverse=True)[1].ravel()
    for p in np.flatnonzero(np.bincount(point) > 1):
        ys = y[point == p]
        terms.extend(0.5 * (ys[1:] - ys[:-1]) ** 2)
    if not terms:
        return float("nan"), 0
    return float(np.sqrt(np.median(terms) / 0.455)), len(terms)


def noise_error(campaign: Campaign, component: str) -> tuple[float, float, int]:
    """(error, sigma, triples): the share of the sum of squares about the mean of ``component`` that the
    campaign's own noise (:func:`noise_sd`) would leave, n sigma^2 / SS = sigma^2 / variance (NaN without
    an estimate or with fewer than two measurements), sigma and the triples it rests on."""
    sigma, triples = noise_sd(campaign, component)
    y = getattr(campaign, component)
    y = y[np.isfinite(y)]
    var = float(np.var(y)) if y.size > 1 else 0.0
    error = sigma**2 / var if triples and np.isfinite(sigma) and var > 0 else float("nan")
    return error, sigma, triples
