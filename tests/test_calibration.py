"""Calibration (first part): Levenberg-Marquardt fit of every coefficient, held-out statistics."""

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.calibration import fit_ukc, heldout_mask, regression_stats
from rudderjax.coefficients import null_coefficients
from rudderjax.synthetic import generate_campaign


def test_regression_stats_are_the_papers_trend_line():
    x = np.linspace(-2, 3, 50)
    s = regression_stats(0.9 * x + 0.1, x)
    assert s["slope"] == pytest.approx(0.9) and s["intercept"] == pytest.approx(0.1) and s["r2"] == pytest.approx(1.0)
    assert s["rmse"] == pytest.approx(np.sqrt(np.mean((0.1 - 0.1 * x) ** 2)))


def test_heldout_split_is_by_test_and_seeded(kcs):
    c = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,))
    m = heldout_mask(c, 0.25, seed=4)
    assert 0.1 < m.mean() < 0.4
    for tid in np.unique(c.test_id):
        assert len(set(m[c.test_id == tid])) == 1  # whole tests, never split
    np.testing.assert_array_equal(m, heldout_mask(c, 0.25, seed=4))


def test_fit_from_poor_start_predicts_heldout_tests(kcs):
    """From the plain model (constant K_m, zeta, w_T, one k_H, no uplift, no torque terms) the joint fit
    of all tables reaches held-out R^2 >= 0.99 for F_X, F_Y and >= 0.97 for F_Q on 2 % noise."""
    camp = generate_campaign(kcs, size="small", noise=0.02, seed=1, ukc=(1.0,))
    held = heldout_mask(camp, 0.2)
    start = null_coefficients(eta=0.7, K_m=0.5, zeta=0.9, w_T=0.2, k_H=0.6)
    res = fit_ukc(kcs, camp, start=start, heldout=held)
    assert res.converged
    h = res.stats_heldout
    assert h["F_X"]["r2"] >= 0.99 and h["F_Y"]["r2"] >= 0.99 and h["F_Q"]["r2"] >= 0.97, h
    for k in ("F_X", "F_Y", "F_Q"):
        assert abs(h[k]["slope"] - 1) < 0.05
    # the fitted set is a usable coefficient set
    f = rj.rudder_forces(kcs, res.coefficients, u=0.5, v=0.0, r=0.0, n=5.0, delta=10.0)
    assert np.isfinite(float(f.F_Y))
    assert res.identifiable.any() and (~res.identifiable).any()  # a small campaign does not fix every knot
