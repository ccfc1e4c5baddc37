"""Cross-validation by test: the folds, the cross-validated error and its noise floor, and the paired
test-by-test comparison of two models (:mod:`rudderjax.calibration.growth`'s model selection)."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
from scipy import stats

from ..campaign import FORCES, Campaign

__all__ = ["CVSummary", "fold_ids", "cv_summary", "median_over_tests", "paired_z"]


@dataclasses.dataclass(frozen=True)
class CVSummary:
    """The cross-validated error of a model (:func:`cv_summary`).

    Attributes:
        error: the mean over the measured components of the held-out SS over the SS about the mean.
        r2: per measured component, 1 - its error (the cross-validated R^2).
        per_test: each test's share of ``error`` (they sum to it), to compare two models test by test.
        floor: the error the noise alone would leave (per component the median over tests of the mean
            squared held-out residual, times the samples, over the SS about the mean, or the campaign's own
            noise where :func:`cv_summary` is given it and it is larger; then the mean).
        floors: that per component (keyed as ``r2``).
    """

    error: float
    r2: dict
    per_test: np.ndarray = dataclasses.field(repr=False)
    floor: float
    floors: dict = dataclasses.field(default_factory=dict)


def fold_ids(campaign: Campaign, folds: int = 5, seed: int = 0) -> np.ndarray:
    """Per sample, its fold 0..folds-1: whole tests, stratified by test type and ukc (within each, the
    tests in the order of a seeded hash of their id, dealt round-robin)."""
    out = np.zeros(len(campaign), int)
    groups: dict = {}
    for tid, tt, u in zip(campaign.test_id, campaign.test_type, campaign.ukc):
        groups.setdefault((tt, float(u)), set()).add(tid)
    offset = 0
    for key in sorted(groups, key=str):
        tids = sorted(groups[key], key=lambda t: hashlib.sha256(f"{seed}:{t}".encode()).hexdigest())
        for i, tid in enumerate(tids):
            out[campaign.test_id == tid] = (offset + i) % folds
        offset += len(tids)  # the next type starts where this one stopped: folds of even size
    return out


def median_over_tests(sq, ok, test_index) -> float:
    """The median over the tests (``test_index`` per sample) of each test's mean of ``sq`` over its samples
    ``ok`` (tests without any left out): the noise level, near the noise's where a misfit is confined to
    some tests."""
    tests = test_index.max() + 1
    counts = np.bincount(test_index[ok], minlength=tests)
    return float(np.median(np.bincount(test_index, sq, tests)[counts > 0] / counts[counts > 0]))


def cv_summary(sq, meas, ok, test_index, names=FORCES, noise=None) -> CVSummary:
    """The cross-validated error (:class:`CVSummary`) of held-out squared residuals ``sq`` (3 x samples; 0
    where not measured) of the measurements ``meas`` (``ok`` where measured; ``test_index`` per sample);
    ``names``: the rows' names (:attr:`rudderjax.Campaign.row_names`); ``noise``: per name, the error the
    measurements' own noise leaves (n sigma^2 / SS about the mean), a lower bound of that row's floor (the
    median over tests is the residual itself where every test is one sample)."""
    sst = np.array([np.sum((meas[i][ok[i]] - meas[i][ok[i]].mean()) ** 2) if ok[i].sum() > 1 else 0.0 for i in range(3)])
    measured = np.flatnonzero(sst > 0)
    tests = test_index.max() + 1
    per_test, floor, err = np.zeros(tests), {}, {}
    for i in measured:
        per_test += np.bincount(test_index, sq[i], tests) / sst[i] / measured.size
        floor[names[i]] = float(median_over_tests(sq[i], ok[i], test_index) * ok[i].sum() / sst[i])
        floor[names[i]] = max(floor[names[i]], (noise or {}).get(names[i], 0.0))
        err[names[i]] = float(sq[i].sum() / sst[i])
    return CVSummary(
        error=float(np.mean(list(err.values()))),
        r2={k: 1.0 - e for k, e in err.items()},
        per_test=per_test,
        floor=float(np.mean(list(floor.values()))),
        floors=floor,
    )


def paired_z(a: CVSummary, b: CVSummary) -> float:
    """How surely model b's held-out errors lie below model a's, test by test: the normal score of
    Wilcoxon's signed-rank statistic of the per-test differences (a - b; zero differences left out, ties
    corrected). Ranks, not sizes: an effect that acts in a few tests (quadrant 4, the bollard tests)
    scores as surely as one that acts everywhere, and one large test does not decide it."""
    d = np.asarray(a.per_test) - np.asarray(b.per_test)
    d = d[d != 0]
    n = d.size
    if n == 0:
        return 0.0
    ranks = stats.rankdata(np.abs(d))
    _, counts = np.unique(ranks, return_counts=True)
    var = n * (n + 1) * (2 * n + 1) / 24.0 - np.sum(counts**3 - counts) / 48.0
    return float((ranks[d > 0].sum() - n * (n + 1) / 4.0) / np.sqrt(var)) if var > 0 else 0.0
