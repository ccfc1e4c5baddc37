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
    directions, I_eff the information left after the base directions, s^2 the residual variance;
    LM ~ chi^2 with df = rank(I_eff) under the null.

    Returns:
        {candidate: {"statistic", "df", "z" (Wilson-Hilferty normal score), "p_value"}}.
    """
    J = problem.jacobian(jnp.asarray(z), *args)
    r = np.asarray(problem.residuals(jnp.asarray(z), *args))
    n_data = int(np.asarray(args[2]).sum())
    rows = 3 * np.asarray(args[0]).shape[1]
    J, r = J[:rows], r[:rows]
    Jb = J @ P_base
    s2 = float(r @ r) / max(n_data - P_base.shape[1], 1)
    Ab = Jb.T @ Jb
    Ab_inv = np.linalg.pinv(Ab, rcond=1e-12)
    r_eff = r - Jb @ (Ab_inv @ (Jb.T @ r))  # the efficient score: the residual left after the base directions
    out = {}
    for name in candidates:
        Pe = directions_matrix(effect_directions(name, index, separate=separate), index.n)
        if Pe.shape[1] == 0:
            continue
        Je = J @ Pe
        g = Je.T @ r_eff
        C = Je.T @ Jb
        I_eff = Je.T @ Je - C @ Ab_inv @ C.T
        evals, evecs = np.linalg.eigh(0.5 * (I_eff + I_eff.T))
        keep = evals > 1e-10 * max(float(evals.max()), 1e-300)
        df = int(keep.sum())
        proj = evecs[:, keep].T @ g
        stat = float(np.sum(proj**2 / evals[keep]) / s2)
        out[name] = {"statistic": stat, "df": df, "z": _wilson_hilferty(stat, df), "p_value": _chi2_sf(stat, df)}
    return out
