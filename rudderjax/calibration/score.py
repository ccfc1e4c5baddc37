"""Score tests of candidate effects at a fit of the base model, without fitting them."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..effects import effect_directions

__all__ = ["score_tests", "directions_matrix"]


def directions_matrix(pairs, p: int) -> np.ndarray:
    """The (parameters x directions) matrix of (parameter indices, weights) pairs."""
    P = np.zeros((p, len(pairs)))
    for k, (idx, w) in enumerate(pairs):
        P[idx, k] = w
    return P


def _chi2_sf(x, df):
    return float(jax.scipy.special.gammaincc(df / 2.0, x / 2.0)) if df > 0 else 1.0


def _wilson_hilferty(x, df):
    if df <= 0:
        return 0.0
    return float(((x / df) ** (1 / 3) - (1 - 2 / (9 * df))) / np.sqrt(2 / (9 * df)))


def score_tests(problem, z, P_base, candidates, index, args, *, separate):
    """Score (Lagrange-multiplier) statistic of each candidate effect at the fit ``z`` of the model with
    directions ``P_base``: LM = g^T I_eff^-1 g / s^2, g = J_e^T r the gradient along the effect's
    directions, I_eff the information left after the base directions, s^2 the residual variance (over
    the data rows less the rank of the base directions' Jacobian); LM ~ chi^2 with df = rank(I_eff) under
    the null. It depends on the base model only through the space its directions span: a direction the
    data do not see, a repeated one or another basis of the same directions leave it unchanged.

    Returns:
        {candidate: {"statistic", "df", "z" (Wilson-Hilferty normal score), "p_value"}}.
    """
    J = problem.jacobian(jnp.asarray(z), *args)
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    n_data = int(np.asarray(args[2]).sum())
    rows = 3 * np.asarray(args[0]).shape[1]
    J, r = J[:rows], r[:rows]
    # an orthonormal basis of the base directions' Jacobian columns (its rank by the singular values):
    # the projections below then depend on the space the directions span, not on their basis
    U, sv, _ = np.linalg.svd(J @ P_base, full_matrices=False)
    Q = U[:, sv > 1e-7 * max(float(sv.max(initial=0.0)), 1e-300)]
    s2 = float(r @ r) / max(n_data - Q.shape[1], 1)
    r_eff = r - Q @ (Q.T @ r)  # the efficient score: the residual left after the base directions
    out = {}
    for name in candidates:
        Pe = directions_matrix(effect_directions(name, index, separate=separate), index.n)
        if Pe.shape[1] == 0:
            continue
        Je = J @ Pe
        raw = float(np.max(np.sum(Je * Je, axis=0)))  # the effect's own information, before the projection
        Je = Je - Q @ (Q.T @ Je)  # the effect's directions less what the base ones already explain
        g = Je.T @ r_eff
        I_eff = Je.T @ Je
        evals, evecs = np.linalg.eigh(0.5 * (I_eff + I_eff.T))
        keep = evals > 1e-10 * raw if raw > 0 else np.zeros(evals.shape, bool)
        df = int(keep.sum())
        proj = evecs[:, keep].T @ g
        stat = float(np.sum(proj**2 / evals[keep]) / s2)
        out[name] = {"statistic": stat, "df": df, "z": _wilson_hilferty(stat, df), "p_value": _chi2_sf(stat, df)}
    return out
