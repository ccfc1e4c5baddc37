"""Standard errors of a fit: the Gauss-Newton covariance s^2 (J^T J + R^T R)^-1 at the optimum.

J is the data Jacobian in the natural parameters theta, R the smoothness rows, s^2 the residual
variance. A value is *identifiable* when its standard error is below 5 % of max(|value|, 0.05);
values with no data gradient at all (a torque table the chosen torque model does not use, a knot no
sample reaches) are reported with their reason.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["standard_errors", "identifiability"]


def standard_errors(problem, z, free, args, rows: int):
    """Gauss-Newton standard errors in theta of the ``free`` parameters at z (NaN for the others).

    Args:
        problem: the :class:`rudderjax.calibration.Problem`; z: the optimum; free: bool per parameter.
        args: the residual arguments of the final stage; rows: the number of data rows (3 x samples).

    Returns:
        (stderr, no_gradient): per parameter, and whether its data column is zero.
    """
    J = np.asarray(problem.jacobian(jnp.asarray(z), *args))
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    dtheta_dz = problem.dtheta_dz(z)
    conv_J = J / np.where(dtheta_dz == 0, 1.0, dtheta_dz)[None, :]
    J_data, J_reg = conv_J[:rows][:, free], conv_J[rows:][:, free]
    n_data = int(np.asarray(args[2]).sum())
    dof = max(n_data - int(free.sum()), 1)
    s2 = float(r[:rows] @ r[:rows]) / dof
    # A proper inverse (eigen-decomposition with a floor), not a pseudo-inverse: a direction the data
    # do not fix (e.g. zeta and w_T apart at n = 0, where only zeta (1 - w_T) enters) gets a large
    # standard error instead of none.
    A = J_data.T @ J_data + J_reg.T @ J_reg
    evals, evecs = np.linalg.eigh(A)
    floor = 1e-12 * max(float(evals.max()), 1e-300)
    cov = (evecs / np.maximum(evals, floor)) @ evecs.T * s2
    stderr = np.full(len(free), np.nan)
    stderr[free] = np.sqrt(np.clip(np.diag(cov), 0, None))
    no_gradient = np.zeros(len(free), bool)
    no_gradient[free] = np.all(J_data == 0, axis=0)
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
    identifiable = np.isfinite(stderr) & (stderr < 0.05 * np.maximum(np.abs(theta), 0.05))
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
