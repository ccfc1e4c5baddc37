"""Calibration: fit every coefficient table and scalar to a captive-test campaign by Levenberg-Marquardt.

First version (issue 4, in progress): one joint Levenberg-Marquardt fit per ukc of all table values
(on the ship's knots refined by a uniform grid, :func:`rudderjax.sensitivity.refine_tables`) and of
eta and delta0, with

* constraints by reparameterisation (K_m, eta in (0, 1) by a sigmoid; zeta, k_Hv, k_Hr > 0 by a
  softplus; w_T < 1 as 1 - softplus; uplift, delta0 and the torque tables free);
* residuals (model - measured) / sd(measured) per component, samples whose component was not
  measured left out;
* a smoothness penalty on the second differences of every periodic table (``smoothness``);
* an optional Huber loss (``huber``: the residual scale beyond which a sample counts linearly);
* a held-out split by test_id, so that the reported statistics are out of sample;
* standard errors from the Gauss-Newton approximation (J^T J)^-1 s^2, and a flag where a value
  is not identifiable from the campaign (no data gradient).

Jacobians come from ``jax.jacfwd``; every iteration is one compiled call. Not yet here: the staged
order of the paper, the thrust identity for w_T, the scipy comparison benchmark.
"""

from __future__ import annotations

import dataclasses
import hashlib

import jax
import jax.numpy as jnp
import numpy as np

from .campaign import FORCES, Campaign
from .coefficients import Coefficients, CoefficientsByUKC
from .model import evaluate, select_coefficients
from .sensitivity import parameters, refine_tables
from .ship import Ship

__all__ = ["FitResult", "heldout_mask", "regression_stats", "fit_ukc"]

_SIGMOID = ("K_m", "eta")
_SOFTPLUS = ("zeta", "k_Hv", "k_Hr")


def heldout_mask(campaign: Campaign, fraction: float = 0.2, seed: int = 0) -> np.ndarray:
    """Samples of the held-out tests: a test is held out when the hash of (seed, test_id) falls below ``fraction``."""
    out = np.zeros(len(campaign), bool)
    for tid in np.unique(campaign.test_id):
        h = int(hashlib.sha256(f"{seed}:{tid}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
        if h < fraction:
            out[campaign.test_id == tid] = True
    return out


def regression_stats(modelled, measured) -> dict:
    """The paper's Tables 2/3: the trend line F_mod = slope F_meas + intercept, its R^2, and the rmse."""
    x, y = np.asarray(measured, float), np.asarray(modelled, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 2 or np.ptp(x) == 0:
        return {"slope": float("nan"), "intercept": float("nan"), "r2": float("nan"), "rmse": float("nan"), "n": int(x.size)}
    slope, intercept = np.polyfit(x, y, 1)
    r = np.corrcoef(x, y)[0, 1]
    return {
        "slope": float(slope),
        "intercept": float(intercept),
        "r2": float(r * r),
        "rmse": float(np.sqrt(np.mean((y - x) ** 2))),
        "n": int(x.size),
    }


def _transforms(names):
    """Per parameter: 0 free, 1 sigmoid (0, 1), 2 softplus (> 0), 3 one minus softplus (< 1)."""
    kind = []
    for nm in names:
        field = nm.split("@")[0].split(".")[-1]
        kind.append(1 if field in _SIGMOID else 2 if field in _SOFTPLUS else 3 if field == "w_T" else 0)
    return np.asarray(kind)


def _forward(z, kind):
    return jnp.where(
        kind == 1, jax.nn.sigmoid(z), jnp.where(kind == 2, jax.nn.softplus(z), jnp.where(kind == 3, 1.0 - jax.nn.softplus(z), z))
    )


def _inverse(theta, kind):
    t = np.asarray(theta, float)
    eps = 1e-9
    sig = np.log(np.clip(t, eps, 1 - eps) / (1 - np.clip(t, eps, 1 - eps)))
    sp = np.log(np.expm1(np.clip(t, eps, None)))
    sp3 = np.log(np.expm1(np.clip(1.0 - t, eps, None)))
    return np.where(kind == 1, sig, np.where(kind == 2, sp, np.where(kind == 3, sp3, t)))


def _smoothness_rows(names):
    """Index triples (i-1, i, i+1) of neighbouring knots within each periodic table of >= 3 knots."""
    groups = {}
    for i, nm in enumerate(names):
        if "@" in nm:
            groups.setdefault(nm.split("@")[0], []).append(i)
    rows = []
    for idx in groups.values():
        m = len(idx)
        if m >= 3:
            rows += [(idx[(j - 1) % m], idx[j], idx[(j + 1) % m]) for j in range(m)]
    return np.asarray(rows, int).reshape(-1, 3)


@dataclasses.dataclass
class FitResult:
    """A fitted coefficient set with its uncertainty and statistics (one ukc)."""

    coefficients: Coefficients
    names: list
    theta: np.ndarray
    stderr: np.ndarray
    identifiable: np.ndarray
    loss: float
    iterations: int
    converged: bool
    stats_fit: dict
    stats_heldout: dict
    counts: dict


def fit_ukc(
    ship: Ship,
    campaign: Campaign,
    *,
    ukc: float = 1.0,
    start=None,
    knot_step_deg: float = 15.0,
    smoothness: float = 0.3,
    huber: float | None = None,
    heldout: np.ndarray | None = None,
    torque_model: str = "5.3",
    max_iter: int = 60,
    tol: float = 1e-10,
) -> FitResult:
    """Fit all coefficients at one ukc by Levenberg-Marquardt (see the module docstring)."""
    sel = np.isclose(campaign.ukc, ukc)
    if not sel.any():
        raise ValueError(f"the campaign has no samples at ukc = {ukc}")
    held = np.zeros(len(campaign), bool) if heldout is None else np.asarray(heldout, bool)
    c0 = start if start is not None else ship.coefficients
    c0 = refine_tables(select_coefficients(c0, ukc if isinstance(c0, CoefficientsByUKC) else None), knot_step_deg)
    theta0, names, rebuild = parameters(c0)
    kind = _transforms(names)
    z0 = jnp.asarray(_inverse(np.asarray(theta0), kind))
    smooth = _smoothness_rows(names)

    def arrays(mask):
        sub = campaign.select(mask)
        pts = [jnp.asarray(getattr(sub, k)) for k in ("u", "v", "r", "n")] + [jnp.deg2rad(jnp.asarray(sub.delta))]
        meas = np.stack([getattr(sub, k) for k in FORCES])
        w = np.isfinite(meas)
        return pts, jnp.asarray(np.where(w, meas, 0.0)), jnp.asarray(w.astype(float))

    fit_mask, test_mask = sel & ~held, sel & held
    pts, meas, w = arrays(fit_mask)
    scale = jnp.asarray([float(np.nanstd(getattr(campaign, k)[fit_mask])) or 1.0 for k in FORCES])

    def model(z, pts):
        out = evaluate(ship, rebuild(_forward(z, kind)), *pts, torque_model=torque_model)
        return jnp.stack([out.F_X, out.F_Y, out.F_Q])

    def residuals(z):
        r = (model(z, pts) - meas) / scale[:, None] * w
        if huber is not None:  # sqrt of the Huber loss, sign kept: least squares on it is Huber
            a = jnp.abs(r)
            r = jnp.sign(r) * jnp.sqrt(jnp.where(a <= huber, a * a, 2 * huber * a - huber * huber))
        theta = _forward(z, kind)
        reg = smoothness * (theta[smooth[:, 0]] - 2 * theta[smooth[:, 1]] + theta[smooth[:, 2]]) if smooth.size else jnp.zeros(0)
        return jnp.concatenate([r.ravel(), reg])

    res_j = jax.jit(residuals)
    jac_j = jax.jit(jax.jacfwd(residuals))
    z = z0
    r = res_j(z)
    loss = float(r @ r)
    lam, converged, it = 1e-3, False, 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
        J = jac_j(z)
        g = J.T @ r
        H = J.T @ J
        while True:
            step = jnp.linalg.solve(H + lam * jnp.diag(jnp.diag(H) + 1e-12), -g)
            r_new = res_j(z + step)
            loss_new = float(r_new @ r_new)
            if loss_new < loss:
                break
            lam *= 10.0
            if lam > 1e12:
                break
        if loss_new >= loss:
            converged = True
            break
        improvement = (loss - loss_new) / max(loss, 1e-300)
        z, r, loss = z + step, r_new, loss_new
        lam = max(lam / 3.0, 1e-9)
        if improvement < tol:
            converged = True
            break

    # Gauss-Newton standard errors in theta, from the data part of the Jacobian
    n_data = int(np.sum(np.asarray(w)))
    J = np.asarray(jac_j(z))
    rows = 3 * meas.shape[1]
    J_data = J[:rows]
    dtheta_dz = np.asarray(jax.jacfwd(lambda zz: _forward(zz, kind))(z)).diagonal()
    J_theta = J_data / np.where(dtheta_dz == 0, 1.0, dtheta_dz)[None, :]
    JtJ = J_theta.T @ J_theta
    dof = max(n_data - J.shape[1], 1)
    s2 = float(np.asarray(r[:rows]) @ np.asarray(r[:rows])) / dof
    reg_J = J[rows:] / np.where(dtheta_dz == 0, 1.0, dtheta_dz)[None, :] if J.shape[0] > rows else np.zeros((0, J.shape[1]))
    # A proper inverse (eigen-decomposition with a floor), not a pseudo-inverse: a direction the data
    # do not fix (e.g. zeta and w_T apart at n = 0, where only zeta (1 - w_T) enters) gets a large
    # standard error instead of none.
    A = JtJ + reg_J.T @ reg_J
    evals, evecs = np.linalg.eigh(A)
    floor = 1e-12 * max(float(evals.max()), 1e-300)
    cov = (evecs / np.maximum(evals, floor)) @ evecs.T * s2
    stderr = np.sqrt(np.clip(np.diag(cov), 0, None))
    theta_now = np.asarray(_forward(z, kind))
    identifiable = stderr < 0.05 * np.maximum(np.abs(theta_now), 0.05)
    theta = np.asarray(_forward(z, kind))
    fitted = rebuild(jnp.asarray(theta))

    def stats(mask):
        if not mask.any():
            return {}
        p, m_meas, _ = arrays(mask)
        m_mod = np.asarray(model(z, p))
        sub = campaign.select(mask)
        return {k: regression_stats(m_mod[i], getattr(sub, k)) for i, k in enumerate(FORCES)}

    return FitResult(
        coefficients=fitted,
        names=names,
        theta=theta,
        stderr=stderr,
        identifiable=identifiable,
        loss=loss,
        iterations=it,
        converged=converged,
        stats_fit=stats(fit_mask),
        stats_heldout=stats(test_mask),
        counts=campaign.select(sel).counts(),
    )
