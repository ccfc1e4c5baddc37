"""Levenberg-Marquardt on the calibration's sparse Jacobians: normal equations from one sparse
product, a Cholesky step with an LU fallback, Marquardt scaling and adaptive damping."""

from __future__ import annotations

import time

import jax.numpy as jnp
import numpy as np
from scipy import linalg, sparse
from threadpoolctl import threadpool_limits

__all__ = ["levenberg_marquardt", "stage_directions", "gram", "select_columns", "damped_step"]


def stage_directions(names, free, tied) -> np.ndarray:
    """Columns of the parameter directions a stage moves: one per free parameter, with each longitudinal
    parameter moved together with its lateral counterpart when ``tied`` (one shared inflow set).

    Args:
        names: the parameters' display names (:attr:`rudderjax.parameters.ParameterIndex.names`): a
            lateral parameter's counterpart is the longitudinal one of the same coefficient and knot.
        free: per parameter, whether the stage moves it.
    """
    index = {nm: i for i, nm in enumerate(names)}
    cols = []
    for i, nm in enumerate(names):
        if not free[i]:
            continue
        if tied and nm.startswith("longitudinal.") and free[index.get("lateral." + nm[13:], i)]:
            continue  # moved with its lateral counterpart
        col = np.zeros(len(names))
        col[i] = 1.0
        if tied and nm.startswith("lateral."):
            j = index.get("longitudinal." + nm[8:])
            if j is not None and free[j]:
                col[j] = 1.0
        cols.append(col)
    return np.asarray(cols).reshape(-1, len(names)).T


def gram(J: sparse.csc_matrix) -> np.ndarray:
    """J^T J (dense) of a sparse Jacobian, from the sparse product.

    The pattern's entries that are exactly zero at this point (e.g. a table value of the uplift at
    samples outside quadrant 4) are dropped first. Measured on the paper-size campaign (27,151 x 365,
    4 % of the entries in the pattern, 2 % nonzero): 7.6 ms, against 46 ms for the dense product (and
    139 ms to expand the dense Jacobian first), and 8.1 ms with the columns that reach more than a
    tenth of the rows (eta, delta0, ...) multiplied as a dense block; on the small campaign (1561 x
    375) 0.43 ms, against 1.9 ms with that dense block.
    """
    J.eliminate_zeros()  # in place: the LM loop passes a matrix of its own (see ProbePattern.assemble)
    return (J.T @ J).toarray()


def select_columns(J: sparse.csc_matrix, cols) -> sparse.csc_matrix:
    """``J[:, cols]``; without copying the data when ``cols`` is increasing and every column left out
    is empty (a stage that moves every fitted parameter)."""
    if np.all(np.diff(cols) > 0):
        counts = np.diff(J.indptr)
        if counts[cols].sum() == J.nnz:
            return sparse.csc_matrix((J.data, J.indices, np.append(J.indptr[cols], J.nnz)), shape=(J.shape[0], len(cols)))
    return J[:, cols]


def damped_step(H, g, lam, d):
    """The Levenberg-Marquardt step -(H + lam diag(d))^-1 g (Cholesky; LU if the matrix is not
    numerically positive definite).

    LAPACK gets the transpose of the C-ordered sum, a Fortran-ordered view of the same (symmetric)
    matrix, and factors its lower triangle in place: no copy, and on 375 parameters 0.87 ms
    against 1.14 ms for scipy's ``cho_factor`` (upper triangle of a Fortran copy).
    """
    A = H.copy()
    A.flat[:: A.shape[0] + 1] += lam * d
    c, info = linalg.lapack.dpotrf(A.T, lower=1, overwrite_a=1, clean=0)
    if info == 0:
        x, info = linalg.lapack.dpotrs(c, g, lower=1)
        if info == 0:
            return -x
    return -np.linalg.solve(H + lam * np.diag(d), g)


_DENSE_P = 0.15
"""Directions per parameter above which the normal equations are P^T (J^T J) P instead of (J P)^T (J P),
the faster of the two there (docs/validation.md, "Constants")."""


_RHO_MIN = 0.25
"""A step whose decrease is below this share of the Gauss-Newton model's prediction raises the damping
(x4) and cannot end the fit: a small decrease where the model expected a large one is a step cut short
by the curvature, not convergence. Without it a fit warm-started from the plain model's fit on the
HMRI KVLCC2 runs stopped after one step (loss 60.0, jet swirl 0.002) where the null start reaches 31.8."""


def levenberg_marquardt(problem, z, P, args, *, max_iter: int = 60, tol: float = 1e-10, trace=None):
    """Minimise |r(z)|^2 over z = z0 + P y (Marquardt scaling, adaptive damping).

    Each iteration takes one sparse Jacobian from the probes' forward passes and forms the normal
    equations from its nonzeros (:func:`gram`); a rejected step costs one residual evaluation.

    Args:
        problem: a :class:`rudderjax.calibration.Problem` with its Jacobian pattern set.
        z: the start (unconstrained parameters); P: the directions (parameters x directions).
        args: the residual arguments (pts, meas, w, scale, smooth_factor).
        trace: None, or a list to which (seconds since the first residual, loss) is appended per accepted step.

    Returns:
        (z, loss, iterations, converged).
    """
    t0 = time.perf_counter()  # the trace's clock: from the first residual on
    z = np.asarray(z, float).copy()
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    loss = float(r @ r)
    if P.shape[1] == 0:
        return z, loss, 0, True
    select = np.all((P != 0).sum(axis=0) == 1) and np.all(P.max(axis=0) == 1)
    cols = np.argmax(P, axis=0)  # used when every direction is one parameter: a column selection
    P_sparse = sparse.csr_matrix(P)
    # One BLAS thread: the matrices are small (parameters x parameters), and BLAS threads that
    # spin between calls take the cores from XLA's Jacobian (measured on 2 cores, paper-size
    # campaign: 2.2 s to the final loss against 3.7 s with BLAS's default threads). The limit is
    # process-wide while the loop runs: BLAS work in other threads of the process runs on one thread too.
    with threadpool_limits(limits=1, user_api="blas"):
        return _lm_loop(problem, z, P, P_sparse, args, r, loss, select, cols, t0, max_iter=max_iter, tol=tol, trace=trace)


def _lm_loop(problem, z, P, P_sparse, args, r, loss, select, cols, t0, *, max_iter, tol, trace):
    lam, converged, it = 1e-3, False, 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
        J = problem.jacobian_sparse(jnp.asarray(z), *args)
        if select:
            J = select_columns(J, cols)
            g, H = J.T @ r, gram(J)
        elif P.shape[1] < _DENSE_P * P.shape[0]:
            J = (J @ P_sparse).tocsc()
            g, H = J.T @ r, gram(J)
        else:  # P^T (J^T J) P: J P fills in where directions span many knots (docs/performance.md)
            g = P_sparse.T @ (J.T @ r)
            H = np.asarray(P_sparse.T @ (P_sparse.T @ gram(J)).T)
        d = np.diag(H) + 1e-12 * max(float(np.max(np.diag(H))), 1e-300)
        while True:
            step = damped_step(H, g, lam, d)
            z_new = z + P @ step
            r_new = np.asarray(problem.residuals(jnp.asarray(z_new), *args))
            loss_new = float(r_new @ r_new)
            if np.isfinite(loss_new) and loss_new < loss:
                break
            lam *= 10.0
            if lam > 1e12:
                break
        if not (loss_new < loss):
            converged = True
            break
        improvement = (loss - loss_new) / max(loss, 1e-300)
        predicted = -(2.0 * g @ step + step @ H @ step)  # the decrease the Gauss-Newton model expected
        agrees = loss - loss_new >= _RHO_MIN * predicted
        z, r, loss = z_new, r_new, loss_new
        if trace is not None:
            trace.append((time.perf_counter() - t0, loss))
        lam = max(lam / 3.0, 1e-9) if agrees else lam * 4.0
        if improvement < tol and agrees:  # a small decrease the model also expected: converged
            converged = True
            break
    return z, loss, it, converged
