"""Standard errors of a fit at the optimum, and which values the data identify.

Four estimators of the covariance of the fitted values (:data:`ESTIMATORS`), with A = [A_d; A_s] the
Jacobian of the data rows and of the smoothness rows in the fitted directions, r_d, r_s their
residuals at the optimum and H = A^T A:

* ``"gauss-newton"``: s^2 H^-1 with s^2 = r_d^T r_d / (n - p): one residual variance for every
  component and sample, and no bias.
* ``"sandwich"``: the robust covariance clustered by test, H^-1 (c sum_g A_g^T r_g r_g^T A_g +
  s^2 A_s^T A_s) H^-1 with c = G/(G-1) (n-1)/(n-p) over the G tests (rows g of a test): valid when
  the residual variance differs between components and samples and when the residuals of one test
  are correlated (a model error that is systematic along a test). The smoothness rows enter as the
  prior they are (Gauss-Newton's s^2 A_s^T A_s), so that where the penalty alone fixes a value
  (between the data) it keeps the prior's variance, as in Gauss-Newton; without the data rows'
  misfit it is s^2 H^-1.
* ``"gauss-newton+bias"`` and ``"sandwich+bias"`` (bias-aware): the variance above plus the square
  of the smoothing bias b = H^-1 A_s^T r_s, the pull of the smoothness penalty at the optimum (for a
  linear model the expected shift of the estimate from the truth is -H^-1 A_s^T A_s theta; b is its
  plug-in): the standard error is sqrt(var + b^2), so that +-2 of it covers the truth where the
  penalty has flattened a table.

:data:`DEFAULT_ESTIMATOR` is the one the fit reports (chosen by measured coverage on campaigns from
independent generators: docs/performance.md, "Calibration on independent generators").

A value is *identifiable* when the data reach it (its data column is not zero) and its standard
error is below 5 % of max(|value|, 0.05); the others are reported with their reason (a torque table
the torque model does not use, a knot no sample reaches, a standard error too large).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["ESTIMATORS", "DEFAULT_ESTIMATOR", "covariance", "standard_errors", "identifiability", "direction_errors"]

ESTIMATORS = ("gauss-newton", "sandwich", "gauss-newton+bias", "sandwich+bias")
DEFAULT_ESTIMATOR = "sandwich+bias"


def _inverse(H):
    """A proper inverse of the symmetric H (eigen-decomposition with a floor), not a pseudo-inverse: a
    direction the data do not fix (e.g. zeta and w_T apart at n = 0, where only zeta (1 - w_T)
    enters) gets a large standard error instead of none."""
    evals, evecs = np.linalg.eigh(H)
    floor = 1e-12 * max(float(evals.max()) if evals.size else 1.0, 1e-300)
    return (evecs / np.maximum(evals, floor)) @ evecs.T


def covariance(A_data, A_smooth, r_data, r_smooth, *, n_data: int, estimator: str = "gauss-newton", clusters=None):
    """The covariance of the fitted values in the parameterisation of the columns of A, and the smoothing bias.

    Args:
        A_data, A_smooth: the Jacobians of the data rows and of the smoothness rows (rows x p).
        r_data, r_smooth: their residuals at the optimum.
        n_data: the number of data rows with weight (measured values; padding rows are zero).
        estimator: one of :data:`ESTIMATORS` (module docstring).
        clusters: per data row, its test (any labels; rows of weight zero may carry any); the
            sandwich needs them (None: every row its own cluster, the heteroscedasticity-robust form).

    Returns:
        (cov, bias): p x p, and p (zero unless the estimator is bias-aware); the variance to report is
        diag(cov) + bias^2.
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {list(ESTIMATORS)}, got {estimator!r}")
    p = A_data.shape[1]
    Hinv = _inverse(A_data.T @ A_data + A_smooth.T @ A_smooth)
    dof = max(n_data - p, 1)
    if estimator.startswith("gauss-newton"):
        cov = Hinv * (float(r_data @ r_data) / dof)
    else:
        scores = A_data * r_data[:, None]
        if clusters is None:
            codes = np.arange(A_data.shape[0])
        else:
            _, codes = np.unique(np.asarray(clusters), return_inverse=True)
        S = np.zeros((int(codes.max()) + 1 if codes.size else 0, p))
        np.add.at(S, codes, scores)
        G = int(np.count_nonzero(np.any(S != 0, axis=1)))
        factor = G / max(G - 1, 1) * max(n_data - 1, 1) / dof
        # the smoothness rows are a prior, not data: their part of the meat is Gauss-Newton's, so that a
        # value the penalty alone fixes keeps the prior's variance instead of none
        meat = (S.T @ S) * factor + A_smooth.T @ A_smooth * (float(r_data @ r_data) / dof)
        cov = Hinv @ meat @ Hinv
    bias = Hinv @ (A_smooth.T @ r_smooth) if estimator.endswith("+bias") else np.zeros(p)
    return cov, bias


def _row_clusters(clusters, rows: int):
    """Per data row (3 components x N samples, component-major), the test of its sample."""
    if clusters is None:
        return None
    c = np.asarray(clusters)
    N = rows // 3
    if c.size < N:  # padding samples (weight zero) get a cluster of their own
        c = np.concatenate([c.astype(str), np.full(N - c.size, "\0padding")])
    return np.tile(c, 3)


def standard_errors(problem, z, free, args, rows: int, *, estimator: str = "gauss-newton", clusters=None):
    """Standard errors in theta of the ``free`` parameters at z (NaN for the others).

    Args:
        problem: the :class:`rudderjax.calibration.Problem`; z: the optimum; free: bool per parameter.
        args: the residual arguments of the final stage; rows: the number of data rows (3 x samples).
        estimator: one of :data:`ESTIMATORS`; clusters: per fitting sample (in the order of the
            residuals), its test_id, for the sandwich.

    Returns:
        (stderr, no_gradient): per parameter, and whether its data column is zero.
    """
    J = np.asarray(problem.jacobian(jnp.asarray(z), *args))
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    dtheta_dz = problem.dtheta_dz(z)
    conv_J = J / np.where(dtheta_dz == 0, 1.0, dtheta_dz)[None, :]
    J_data, J_reg = conv_J[:rows][:, free], conv_J[rows:][:, free]
    n_data = int(np.asarray(args[2]).sum())
    cov, bias = covariance(J_data, J_reg, r[:rows], r[rows:], n_data=n_data, estimator=estimator,
                           clusters=_row_clusters(clusters, rows))  # fmt: skip
    stderr = np.full(len(free), np.nan)
    stderr[free] = np.sqrt(np.clip(np.diag(cov), 0, None) + bias**2)
    no_gradient = np.zeros(len(free), bool)
    no_gradient[free] = np.all(J_data == 0, axis=0)
    return stderr, no_gradient


def direction_errors(problem, z, P, args, rows: int, *, estimator: str = "gauss-newton", clusters=None):
    """Standard errors in theta of a fit along the directions P (z = z0 + P y): the covariance of y
    (:func:`covariance`, A the data and smoothness Jacobian along P), carried to theta by z = z0 + P y
    and d theta / d z. Parameters no direction moves get NaN. ``estimator``, ``clusters``: as
    :func:`standard_errors`.

    Returns:
        (stderr, no_gradient): per parameter, and whether no sample reaches it (its data column is zero).
    """
    J = np.asarray(problem.jacobian(jnp.asarray(z), *args))
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    A = J @ P
    n_data = int(np.asarray(args[2]).sum())
    cov_y, bias_y = covariance(A[:rows], A[rows:], r[:rows], r[rows:], n_data=n_data, estimator=estimator,
                               clusters=_row_clusters(clusters, rows))  # fmt: skip
    dtheta = problem.dtheta_dz(z)
    var_z = np.einsum("ij,jk,ik->i", P, cov_y, P) + (P @ bias_y) ** 2
    moved = np.any(P != 0, axis=1)
    stderr = np.where(moved, np.abs(dtheta) * np.sqrt(np.clip(var_z, 0, None)), np.nan)
    no_gradient = np.all(J[:rows] == 0, axis=0)
    return stderr, no_gradient


def identifiability(index, theta, stderr, no_gradient, unused, torque_model: str):
    """Which values are identifiable, and for each that is not, why.

    Args:
        index: the :class:`rudderjax.parameters.ParameterIndex`; theta, stderr: per parameter;
        no_gradient: per parameter, no sample reaches it; unused: per parameter, a torque table the
        torque model does not read.

    Returns:
        (identifiable, reasons): a bool array and {display name: reason}.
    """
    identifiable = np.isfinite(stderr) & (stderr < 0.05 * np.maximum(np.abs(theta), 0.05)) & ~np.asarray(no_gradient, bool)
    reasons = {}
    for i, nm in enumerate(index.names):
        if identifiable[i]:
            continue
        if unused[i]:
            reasons[nm] = f"not used by torque model {torque_model}"
        elif no_gradient[i]:
            reasons[nm] = "no data gradient: no sample of the campaign reaches this value"
        else:
            reasons[nm] = (
                f"standard error {stderr[i]:.3g} is more than 5 % of max(|value|, 0.05) = {max(abs(theta[i]), 0.05):.3g}"
            )
    return identifiable, reasons
