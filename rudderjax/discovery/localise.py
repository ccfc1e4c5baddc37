"""Where model and measurement disagree: the held-out gap, the noise level, residuals by bin."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from scipy import stats

from ..campaign import Campaign
from ..kinematics import quadrant
from ..ship import Ship

__all__ = ["gap", "noise_gap", "localise", "regions", "unexplained"]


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


_AXES = (("eps*", 45.0), ("delta", 10.0), ("beta", 30.0), ("gamma", 10.0))
"""The angles the residuals are binned along, with their bin widths [deg]."""


def _angles(sub: Campaign, ship: Ship) -> dict:
    """Per sample, the angles of :data:`_AXES` [deg] in [-180, 180)."""
    u, v, r, n = sub.u, sub.v, sub.r, sub.n
    raw = {
        "eps*": np.rad2deg(np.arctan2(u, 0.7 * np.pi * n * float(ship.propeller.D_P))),
        "delta": sub.delta,
        "beta": np.rad2deg(np.arctan2(-v, u)),
        "gamma": np.rad2deg(np.arctan2(0.5 * r * float(ship.L_pp), u)),
    }
    # +180 deg (e.g. gamma astern at r = 0) into [-180, 180)
    return {k: (np.asarray(x, float) + 180.0) % 360.0 - 180.0 for k, x in raw.items()}


def _edges(step):
    edges = np.arange(-180.0, 180.0 + step, step)
    return list(zip(edges[:-1], edges[1:]))


def _bins(sub: Campaign, ship: Ship):
    """Named bins of the samples: quadrant, test type, eps*, delta, beta, gamma."""
    q = np.asarray(quadrant(jnp.asarray(sub.u), jnp.asarray(sub.n)))
    out = {}
    for k in (1, 2, 3, 4):
        out[f"quadrant {k}"] = q == k
    for t in sorted(set(sub.test_type.tolist())):
        if t:
            out[f"{t} tests"] = sub.test_type == t
    angles = _angles(sub, ship)
    for name, step in _AXES:
        x = angles[name]
        for lo, hi in _edges(step):
            m = (x >= lo) & (x < hi)
            if m.any():
                out[f"{name} in [{lo:g}, {hi:g}) deg"] = m
    return out


def _residuals(pred, sub: Campaign):
    """Per measured row (:attr:`rudderjax.Campaign.row_names`): (name, measured mask, (modelled - measured)
    / sd, NaN where not measured); ``pred``: the model's rows, each sample's pair in its measured frame."""
    for i, (k, meas) in enumerate(zip(sub.row_names, sub.rows())):
        ok = np.isfinite(meas)
        if ok.sum() >= 2:
            yield k, ok, np.where(ok, (pred[i] - np.where(ok, meas, 0.0)) / np.std(meas[ok]), np.nan)


def _squares(pred, sub: Campaign):
    """Per measured component: (name, measured mask, squared residual / sd^2, NaN where not measured)."""
    for k, ok, res in _residuals(pred, sub):
        yield k, ok, res**2


def localise(pred, sub: Campaign, ship: Ship, *, top: int = 8):
    """Bins that carry most of the residual sum of squares, per component (share of that component's SS).

    A bin that holds every measured sample of its component (the only quadrant or test type of a
    campaign) localises nothing and is left out."""
    bins = _bins(sub, ship)
    rows = []
    for k, ok, res2 in _squares(pred, sub):
        res2 = np.where(ok, res2, 0.0)
        total = float(res2.sum()) or 1.0
        for name, m in bins.items():
            cnt = int((m & ok).sum())
            if cnt and cnt < ok.sum():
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


REGION_P = 1e-3
"""Two-sided sign-test p-value (over the tests) below which a run of bins with a one-signed residual is a
systematic region (:func:`regions`): about 70 runs per component are looked at (four angles)."""


def regions(pred, sub: Campaign, ship: Ship, *, p_max: float = REGION_P, min_tests: int = 5) -> list:
    """Where the model lies systematically on one side of the measurements, per component.

    Along each angle of :data:`_AXES` (eps*, delta, beta, gamma) the samples are binned and every
    maximal run of consecutive occupied bins whose mean normalised residual (modelled - measured)/sd has
    one sign is a candidate region; it is kept when its tests' mean residuals in it have that sign more
    often than chance allows (two-sided sign test over the tests, p < ``p_max``, at least ``min_tests``
    tests) and it does not hold every measured sample (a global offset is no place). Ranked by the
    region's share of the component's residual sum of squares.

    A misfit that one sum-of-squares bin cannot show whole (the forward force of the real KVLCC2 runs,
    one-signed from delta = 0 to 20 deg, largest at 10 deg) comes out as one region with its range.

    Returns:
        rows of component, axis, lo, hi [deg], where ("delta in [0, 30) deg"), side ("below": the model
        below the measurements, or "above"), mean (mean normalised residual), tests, same_sign (tests of
        that sign), p_value, share, peak (the bin of the region with the largest mean square), n (samples).
    """
    angles = _angles(sub, ship)
    test_index = np.unique(sub.test_id, return_inverse=True)[1]
    rows = []
    for k, ok, res in _residuals(pred, sub):
        res2 = res**2
        total = float(np.nansum(res2)) or 1.0
        for axis, step in _AXES:
            x = angles[axis]
            occupied = [(lo, hi, m) for lo, hi in _edges(step) if (m := ok & (x >= lo) & (x < hi)).any()]
            signs = [np.sign(res[m].mean()) for _, _, m in occupied]
            start = 0
            for j in range(1, len(occupied) + 1):
                if j < len(occupied) and signs[j] == signs[start]:
                    continue
                run = occupied[start:j]
                side, start = signs[j - 1], j
                m = np.any([r[2] for r in run], axis=0)
                if side == 0 or m.sum() == ok.sum():
                    continue
                t = np.unique(test_index[m])
                if t.size < min_tests:
                    continue
                same = int(sum(np.sign(res[m & (test_index == tt)].mean()) == side for tt in t))
                p = float(stats.binomtest(same, t.size, 0.5).pvalue)
                if p >= p_max:
                    continue
                peak = max(run, key=lambda r: res2[r[2]].mean())
                lo, hi = run[0][0], run[-1][1]
                rows.append(
                    {
                        "component": k,
                        "axis": axis,
                        "lo": float(lo),
                        "hi": float(hi),
                        "where": f"{axis} in [{lo:g}, {hi:g}) deg",
                        "side": "below" if side < 0 else "above",
                        "mean": float(res[m].mean()),
                        "tests": int(t.size),
                        "same_sign": same,
                        "p_value": p,
                        "share": float(res2[m].sum() / total),
                        "peak": f"{axis} in [{peak[0]:g}, {peak[1]:g}) deg",
                        "n": int(m.sum()),
                    }
                )
    rows.sort(key=lambda x: -x["share"])
    return rows


LARGE_BIN = (20, 3.0)
"""(samples, factor): a bin of at least this many samples is unexplained from this factor x the noise level
on (:func:`unexplained`); smaller bins need 5 x. Both levels sit above what effect-free controls reach
(docs/validation.md, "Constants")."""


def unexplained(
    pred,
    sub: Campaign,
    ship: Ship,
    *,
    factor: float = 5.0,
    min_share: float = 0.05,
    alpha: float = 0.01,
    large: tuple = LARGE_BIN,
):
    """Bins whose mean squared residual is above ``factor`` x the median per-test mean square (the noise
    level; ``large[1]`` x in a bin of at least ``large[0]`` samples, :data:`LARGE_BIN`), and above what the
    noise alone would reach in a bin of that many samples once in ``1/alpha`` campaigns over every bin
    looked at (its mean square over the level a chi-squared variate with n degrees of freedom over n;
    Bonferroni over the bins and components): in a bin of three samples the noise reaches 5 x its level
    once in 550 bins, and a campaign looks at a few hundred, so with 300 bins looked at a bin of 3 samples
    needs 7.8 x, of 4 samples 6.5 x, of 6 to 19 the 5 x, of 20 or more the 3 x."""
    bins, looked = _bins(sub, ship), []
    for k, ok, res2 in _squares(pred, sub):
        per_test = [np.nanmean(res2[sub.test_id == t]) for t in np.unique(sub.test_id)]
        ref = float(np.nanmedian(per_test))
        total = float(np.nansum(res2)) or 1.0
        for name, m in bins.items():
            mm = m & ok
            if mm.sum() >= 3:
                looked.append((k, name, int(mm.sum()), float(np.nanmean(res2[mm])), float(np.nansum(res2[mm]) / total), ref))
    rows = []
    for k, name, n, ms, share, ref in looked:
        level = max(factor if n < large[0] else large[1], float(stats.chi2.isf(alpha / len(looked), n)) / n)
        if ms > level * ref and share > min_share:
            rows.append({"where": f"{k}, {name}", "share": share, "mean_square_over_noise": ms / max(ref, 1e-300)})
    rows.sort(key=lambda x: -x["share"])
    return rows
