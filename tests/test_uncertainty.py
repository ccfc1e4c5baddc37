"""The calibration's intervals (rudderjax.calibration.uncertainty): what each estimator covers."""

import numpy as np
import pytest

from rudderjax.calibration.uncertainty import ESTIMATORS, covariance


def _clustered_regression(rng, *, groups=60, per=8, p=3):
    """y = X b + e with e correlated within each group (a shared offset) and larger in one group half."""
    g = np.repeat(np.arange(groups), per)
    X = rng.standard_normal((g.size, p))
    X[:, 0] = np.repeat(rng.standard_normal(groups), per)  # a regressor constant along a test, as a test's speed
    loud = np.where(g < groups // 2, 3.0, 0.5)

    def draw(rng):
        return loud * (rng.standard_normal(groups)[g] + 0.3 * rng.standard_normal(g.size))

    return X, g, draw


def test_clustered_sandwich_covers_where_gauss_newton_does_not(rng):
    """Residuals correlated within a test and of unequal size: over 300 draws the +-2 SE interval of the
    test-clustered sandwich covers the true coefficient about 95 % of the time, Gauss-Newton's far less."""
    X, g, draw = _clustered_regression(rng)
    b = np.array([1.0, -2.0, 0.5])
    hits = {e: 0 for e in ("gauss-newton", "sandwich")}
    empty = np.zeros((0, X.shape[1]))
    for _ in range(300):
        y = X @ b + draw(rng)
        b_hat = np.linalg.lstsq(X, y, rcond=None)[0]
        r = X @ b_hat - y
        for e in hits:
            cov, bias = covariance(X, empty, r, np.zeros(0), n_data=y.size, estimator=e, clusters=g)
            assert np.all(bias == 0)
            hits[e] += abs(b_hat[0] - b[0]) <= 2 * np.sqrt(cov[0, 0])
    assert hits["sandwich"] / 300 >= 0.9, hits
    assert hits["gauss-newton"] / 300 <= 0.7, hits


def test_without_misfit_the_sandwich_is_gauss_newton(rng):
    """Independent residuals of one size, one row per cluster: the sandwich agrees with s^2 H^-1 (to its
    sampling error), the smoothness rows entering both as the same prior."""
    n, p = 4000, 3
    A = rng.standard_normal((n, p))
    R = np.array([[1.0, -2.0, 1.0]]) * 3.0
    r = rng.standard_normal(n)
    gn, _ = covariance(A, R, r, R @ np.ones(p), n_data=n, estimator="gauss-newton")
    sw, _ = covariance(A, R, r, R @ np.ones(p), n_data=n, estimator="sandwich")
    np.testing.assert_allclose(np.sqrt(np.diag(sw)), np.sqrt(np.diag(gn)), rtol=0.05)


def test_bias_aware_adds_the_pull_of_the_smoothness_penalty():
    """A linear fit with a penalty: the bias term is H^-1 A_s^T r_s, the expected shift of the estimate."""
    A = np.eye(3)
    R = np.array([[1.0, -2.0, 1.0]])
    theta_true = np.array([0.0, 1.0, 0.0])  # curved: the penalty pulls the middle value down
    H = A.T @ A + R.T @ R
    theta = np.linalg.solve(H, A.T @ theta_true)  # the noise-free penalised estimate
    r_d = A @ theta - theta_true
    _, bias = covariance(A, R, r_d, R @ theta, n_data=3, estimator="gauss-newton+bias")
    # at the optimum A^T r_d = -R^T r_s: the bias is -H^-1 A^T r_d, the plug-in H^-1 R^T R theta of the
    # true shift H^-1 R^T R theta_true, of the same sign and smaller (theta is flatter than the truth)
    np.testing.assert_allclose(bias, -np.linalg.solve(H, A.T @ r_d), atol=1e-12)
    shift = theta_true - theta
    assert np.all(np.sign(bias) == np.sign(shift)) and np.all(np.abs(bias) < np.abs(shift))
    with pytest.raises(ValueError, match="estimator must be one of"):
        covariance(A, R, A @ theta, R @ theta, n_data=3, estimator="bootstrap")
    assert set(ESTIMATORS) >= {"gauss-newton", "sandwich"}
