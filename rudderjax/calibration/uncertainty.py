"""Standard errors of a fit at the optimum, and which values the data identify.

With A = [A_d; A_s] the Jacobian of the data rows and of the smoothness rows in the fitted
directions, r_d, r_s their residuals at the optimum, H = A^T A, n the measured data rows and p the
directions, the estimators of :data:`ESTIMATORS` are:

* ``"gauss-newton"``: s^2 H^-1 with s^2 = r_d^T r_d / (n - p): one residual variance for every
  component and sample, the model exact, no bias.
* ``"sandwich"``: the robust covariance clustered by test, H^-1 (c sum_g A_g^T r_g r_g^T A_g +
  s^2 A_s^T A_s) H^-1 with c = G/(G-1) (n-1)/(n-p) over the G tests (rows g of a test): valid when
  the residual variance differs between components and samples and when the residuals of one test
  are correlated (a model error that is systematic along a test). The smoothness rows enter as the
  prior they are (Gauss-Newton's s^2 A_s^T A_s), so that where the penalty alone fixes a value
  (between the data) it keeps the prior's variance; without misfit it is s^2 H^-1.
* ``"gauss-newton+bias"``, ``"sandwich+bias"`` (bias-aware): that variance plus the square of the
  biases a fitted value carries, added in quadrature, so that +-2 standard errors cover the truth and
  not only the best value of the model:

  - the *smoothing bias* b_s = H^-1 A_s^T r_s, the pull of the smoothness penalty at the optimum (for
    a linear model the shift of the estimate is H^-1 A_s^T A_s theta_true; b_s is its plug-in);
  - the *representation bias* of a piecewise-linear table (:func:`representation_bias`): the
    least-squares knot values of a smooth function f differ from f at the knots by -f'' h_- h_+ / 12
    (h_-, h_+ the knot spacings on each side; -h^2 f''/12 on a uniform grid, checked numerically),
    f'' from the fitted table's own second differences;
  - for a fit along chosen directions (the grown model), the *selection bias*
    (:func:`selection_bias`): the change of every value when the fit is carried on along the
    directions of the effects the model left out, as the Gauss-Newton step from the optimum along
    the model's and those directions together (on a paper-size campaign it gives the coverage of a
    refit to convergence, without the refit). A grown model's value is conditional on those effects
    being at their null (K_m with eta held at D_P/b); this term is how much that assumption moves it.

:data:`DEFAULT_ESTIMATOR` is the one the fit reports, chosen by the coverage measured on campaigns
from independent generators (docs/performance.md, "Calibration on independent generators").

A value is *identifiable* when the data reach it (its data column is not zero) and its standard
error is below 5 % of max(|value|, 0.05); the others are reported with their reason (a torque table
the torque model does not use, a knot no sample reaches, a standard error too large).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from scipy import sparse

from ..effects import EFFECTS, effect_directions
from ..parameters import identifiable as is_identifiable
from .score import directions_matrix

__all__ = [
    "ESTIMATORS",
    "DEFAULT_ESTIMATOR",
    "covariance",
    "representation_bias",
    "omitted_directions",
    "selection_bias",
    "standard_errors",
    "direction_errors",
    "identifiability",
]

ESTIMATORS = ("gauss-newton", "sandwich", "gauss-newton+bias", "sandwich+bias")
DEFAULT_ESTIMATOR = "gauss-newton+bias"


def _inverse(H):
    """A proper inverse of the symmetric H (eigen-decomposition with a floor), not a pseudo-inverse: a
    direction the data do not fix (e.g. zeta and w_T apart at n = 0, where only zeta (1 - w_T)
    enters) gets a large standard error instead of none."""
    evals, evecs = np.linalg.eigh(H)
    floor = 1e-12 * max(float(evals.max()) if evals.size else 1.0, 1e-300)
    return (evecs / np.maximum(evals, floor)) @ evecs.T


def covariance(A_data, A_smooth, r_data, r_smooth, *, n_data: int, estimator: str = "gauss-newton", clusters=None, A_prior=None):
    """The covariance of the fitted values in the parameterisation of the columns of A, and the smoothing bias.

    Args:
        A_data, A_smooth: the Jacobians of the data rows and of the smoothness rows (rows x p).
        r_data, r_smooth: their residuals at the optimum.
        n_data: the number of data rows with weight (measured values; padding rows are zero).
        estimator: one of :data:`ESTIMATORS` (module docstring).
        clusters: per data row, its test (any labels; rows of weight zero may carry any); the
            sandwich needs them (None: every row its own cluster, the heteroscedasticity-robust form).

        A_prior: None, or the Jacobian of the prior rows (the thrust's information on w_T knots,
            :func:`rudderjax.calibration.wake.thrust_prior`): information like the data's, no smoothing bias.

    Returns:
        (cov, bias): p x p, and the smoothing bias b_s (p; zero unless the estimator is bias-aware).
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {list(ESTIMATORS)}, got {estimator!r}")
    p = A_data.shape[1]
    prior_info = 0.0 if A_prior is None or A_prior.shape[0] == 0 else _dense(A_prior.T @ A_prior)
    Hinv = _inverse(_dense(A_data.T @ A_data + A_smooth.T @ A_smooth) + prior_info)
    dof = max(n_data - p, 1)
    s2 = float(r_data @ r_data) / dof
    if estimator.startswith("gauss-newton"):
        cov = Hinv * s2
    else:
        A_data = _dense(A_data)
        codes = np.arange(A_data.shape[0]) if clusters is None else np.unique(np.asarray(clusters), return_inverse=True)[1]
        S = np.zeros((int(codes.max()) + 1 if codes.size else 0, p))
        np.add.at(S, codes, A_data * r_data[:, None])
        G = int(np.count_nonzero(np.any(S != 0, axis=1)))
        factor = G / max(G - 1, 1) * max(n_data - 1, 1) / dof
        cov = Hinv @ ((S.T @ S) * factor + (_dense(A_smooth.T @ A_smooth) + prior_info) * s2) @ Hinv
    bias = Hinv @ np.asarray(A_smooth.T @ r_smooth).ravel() if estimator.endswith("+bias") else np.zeros(p)
    return cov, bias


def _dense(a) -> np.ndarray:
    """A NumPy array of a dense or a SciPy sparse matrix."""
    return a.toarray() if sparse.issparse(a) else np.asarray(a)


def _zero_columns(J) -> np.ndarray:
    """Per column of a sparse (or dense) matrix, whether every entry is 0 (stored zeros included; a
    matrix without rows: all True)."""
    return np.asarray(abs(J).sum(axis=0)).ravel() == 0


def representation_bias(index, theta) -> np.ndarray:
    """Per parameter, the representation bias of its table's piecewise-linear form (module docstring):
    -f''(x_k) h_- h_+ / 12 at each knot x_k of a table of >= 3 knots, f'' the table's second divided
    difference; 0 for a scalar or a shorter table."""
    theta = np.asarray(theta, float)
    out = np.zeros(theta.size)
    for coefficient, idx in index.groups.items():
        if not index.is_table(coefficient) or idx.size < 3:
            continue
        k, v = index.knots(coefficient), theta[idx]
        h_plus = np.mod(np.roll(k, -1) - k, 2 * np.pi)
        h_minus = np.mod(k - np.roll(k, 1), 2 * np.pi)
        f2 = 2.0 * ((np.roll(v, -1) - v) / h_plus - (v - np.roll(v, 1)) / h_minus) / (h_plus + h_minus)
        out[idx] = -f2 * h_minus * h_plus / 12.0
    return out


def omitted_directions(index, effects) -> np.ndarray:
    """The directions (parameters x directions) of every effect of :data:`rudderjax.effects.EFFECTS` not
    in ``effects`` (the grown model's), in that model's layout of the longitudinal and lateral sets."""
    separate = "separate_xy" in effects
    pairs = []
    for name in EFFECTS:
        if name not in effects:
            pairs += effect_directions(name, index, separate=separate)
    return directions_matrix(pairs, index.n)


def _row_clusters(clusters, rows: int):
    """Per data row (3 components x N samples, component-major), the test of its sample."""
    if clusters is None:
        return None
    c = np.asarray(clusters).astype(str)
    N = rows // 3
    if c.size < N:  # padding samples (weight zero) share a cluster of their own
        c = np.concatenate([c, np.full(N - c.size, "\0padding")])
    return np.tile(c, 3)


def standard_errors(problem, z, free, args, rows: int, *, estimator: str = "gauss-newton", clusters=None, omitted=None):
    """Standard errors in theta of the ``free`` parameters at z (NaN for the others).

    Args:
        problem: the :class:`rudderjax.calibration.Problem`; z: the optimum; free: bool per parameter.
        args: the residual arguments of the final stage; rows: the number of data rows (3 x samples).
        estimator: one of :data:`ESTIMATORS`; clusters: per fitting sample (in the order of the
            residuals), its test_id, for the sandwich.
        omitted: for a bias-aware estimator, bool per parameter: values the fit held that the model
            has (the jet swirl of the full-table schedules), for the selection bias; the problem's
            Jacobian pattern is then set to include them (:meth:`Problem.set_pattern`). None: none.

    Returns:
        (stderr, no_gradient): per parameter, and whether its data column is zero.
    """
    held = np.zeros(len(free), bool) if omitted is None or not estimator.endswith("+bias") else np.asarray(omitted) & ~free
    if held.any():
        problem.set_pattern(np.asarray(args[0]), free | held)
    J = problem.jacobian_sparse(jnp.asarray(z), *args)  # sparse: the dense products took about 0.5 s a ukc at paper size
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    dtheta_dz = problem.dtheta_dz(z)
    conv_J = (J @ sparse.diags(1.0 / np.where(dtheta_dz == 0, 1.0, dtheta_dz))).tocsc()
    cols = np.flatnonzero(free)
    end = J.shape[0] - problem.n_prior  # data rows, smoothness rows, then the prior rows
    J_data, J_reg, J_prior = conv_J[:rows][:, cols], conv_J[rows:end][:, cols], conv_J[end:][:, cols]
    n_data = int(np.asarray(args[2]).sum())
    cov, bias = covariance(
        J_data,
        J_reg,
        r[:rows],
        r[rows:end],
        n_data=n_data,
        estimator=estimator,
        clusters=_row_clusters(clusters, rows),
        A_prior=J_prior,
    )
    if estimator.endswith("+bias"):
        bias = np.hypot(bias, representation_bias(problem.index, problem.forward(z))[free])
        if held.any():
            eye = np.eye(len(free))
            bias = np.hypot(bias, selection_bias(J, r, eye[:, free], eye[:, held], dtheta_dz)[free])
    stderr = np.full(len(free), np.nan)
    stderr[free] = np.sqrt(np.clip(np.diag(cov), 0, None) + bias**2)
    no_gradient = np.zeros(len(free), bool)
    no_gradient[free] = _zero_columns(J_data)
    return stderr, no_gradient


def selection_bias(J, r, P, omitted, dtheta_dz) -> np.ndarray:
    """The selection bias of a fit along the directions P (module docstring), per parameter: the
    Gauss-Newton step from the optimum along P and the ``omitted`` directions together
    (:func:`omitted_directions`), -(A^T A)^-1 A^T r with A = J [P, omitted], carried to theta;
    zero without omitted directions.

    Args:
        J, r: the residual Jacobian (rows x parameters, in z) and the residuals at the optimum.
        dtheta_dz: per parameter, d theta / d z there.
    """
    if omitted is None or np.shape(omitted)[1] == 0:
        return np.zeros(np.shape(P)[0])
    directions = np.hstack([P, omitted])
    A = np.asarray(J @ directions)
    step = -_inverse(A.T @ A) @ (A.T @ r)
    return dtheta_dz * (directions @ step)


def direction_errors(problem, z, P, args, rows: int, *, estimator: str = "gauss-newton", clusters=None, omitted=None):
    """Standard errors in theta of a fit along the directions P (z = z0 + P y): the covariance of y
    (:func:`covariance`, A the data and smoothness Jacobian along P), carried to theta by z = z0 + P y
    and d theta / d z. Parameters no direction moves get NaN.

    Args:
        estimator, clusters: as :func:`standard_errors`.
        omitted: for a bias-aware estimator, the directions the fit left out (:func:`omitted_directions`),
            for the selection bias (:func:`selection_bias`); None: none.

    Returns:
        (stderr, no_gradient): per parameter, and whether no sample reaches it (its data column is zero).
    """
    J = problem.jacobian_sparse(jnp.asarray(z), *args)
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    A = np.asarray(J @ P)
    end = A.shape[0] - problem.n_prior  # data rows, smoothness rows, then the prior rows
    n_data = int(np.asarray(args[2]).sum())
    cov_y, bias_y = covariance(
        A[:rows],
        A[rows:end],
        r[:rows],
        r[rows:end],
        n_data=n_data,
        estimator=estimator,
        clusters=_row_clusters(clusters, rows),
        A_prior=A[end:],
    )
    dtheta = problem.dtheta_dz(z)
    theta = problem.forward(z)
    var = dtheta**2 * (np.einsum("ij,jk,ik->i", P, cov_y, P) + (P @ bias_y) ** 2)
    if estimator.endswith("+bias"):
        var = var + representation_bias(problem.index, theta) ** 2
        var = var + selection_bias(J, r, P, omitted, dtheta) ** 2
    moved = np.any(P != 0, axis=1)
    stderr = np.where(moved, np.sqrt(np.clip(var, 0, None)), np.nan)
    no_gradient = _zero_columns(J[:rows])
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
    identifiable = is_identifiable(stderr, theta) & ~np.asarray(no_gradient, bool)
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
