"""w_T(eps*) from the measured propeller thrust: the thrust identity (4.1) solved per sample, then the
table fitted to the thrust itself."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..campaign import Campaign
from ..parameters import Parameter, ParameterIndex, identifiable
from ..propeller import thrust
from ..ship import Ship
from ..tables import Table
from .arrays import bucket

__all__ = ["wake_from_thrust", "thrust_prior"]


@jax.jit
def _thrust_and_slope(curve, w_T, u, n, rho, D_P):
    """(T_P, dT_P/dw_T) per sample, (4.1); compiled once, not per call of :func:`wake_from_thrust`."""
    return jax.vmap(jax.value_and_grad(lambda w, uu, nn: thrust(curve, uu, nn, rho=rho, D_P=D_P, w_T=w)))(w_T, u, n)


GN_ITERATIONS = 20  # Gauss-Newton iterations on the thrust residuals (it converges in 3-6)
W_MAX = 0.995  # w_T < 1 keeps the inflow's direction (eps in the quadrant of eps*)


_ROOT_GRID = np.linspace(1e-4, 1 - 1e-4, 2001)  # fractions of the quadrant searched for a root of (4.1)


@jax.jit
def _thrust_identity_roots(curve, lo, eps_star, target, s):
    """The root of C_T,total(eps) / cos^2(eps) = target nearest eps* within (lo, lo + 90 deg), per
    sample: the sign changes on the grid lo + s 90 deg, then linear interpolation in the cell.
    Compiled: (samples x 2001) evaluations in one fused program (1.1-1.7 s eagerly on the
    paper-size campaign)."""
    grid = lo[:, None] + s[None, :] * (jnp.pi / 2)
    h = curve.total(grid) / jnp.cos(grid) ** 2 - target[:, None]
    cross = jnp.signbit(h[:, :-1]) != jnp.signbit(h[:, 1:])
    dist = jnp.where(cross, jnp.abs(grid[:, :-1] - eps_star[:, None]), jnp.inf)
    j = jnp.argmin(dist, axis=1)[:, None]
    solved = jnp.isfinite(jnp.take_along_axis(dist, j, axis=1)[:, 0])
    h0, h1 = (jnp.take_along_axis(h, j + k, axis=1)[:, 0] for k in (0, 1))
    e0, e1 = (jnp.take_along_axis(grid, j + k, axis=1)[:, 0] for k in (0, 1))
    return e0 + (e1 - e0) * h0 / jnp.where(h0 - h1 == 0, 1.0, h0 - h1), solved


def wake_from_thrust(ship: Ship, campaign: Campaign, layout: Table, *, smoothness: float = 0.01, min_speed: float | None = None):
    """w_T(eps*) from the measured thrust: solve (4.1) for eps per sample, then fit the table.

    Per sample with n != 0 and |u| >= ``min_speed`` (default 10 % of the ship's reference speed),
    (4.1) reads T_P / (pi/8 rho D_P^2 (0.7 pi n D_P)^2) = C_T,total(eps) / cos^2(eps), solved on a fine
    grid within the quadrant of eps* (1 - w_T > 0 keeps eps there) for the root nearest eps*; then
    w_T = 1 - tan(eps) 0.7 pi n D_P / u. The weighted least-squares fit of those values (solutions
    within -1 < w_T < 1, weights (dT/dw_T)^2, two passes) starts a Gauss-Newton fit of the table to the
    measured thrust itself, on every sample above: sum (T_model - T_P)^2 / var(T_P), with the
    smoothness penalty of the force fit and a weak pull (1e-6 of the best-informed knot's weight)
    towards ``layout``'s values, so that a knot the thrust does not inform keeps its start value; the
    knots stay below 0.995. The per-sample inversion alone is biased where dT/dw_T is small (the
    noise of T_P is magnified and the solutions beyond |w_T| = 1 are cut off on one side only): by up
    to 0.05 at knots the force fit then held. A knot is *identified by the thrust* when less
    than 1 % of its value comes from that pull and its standard error is below 5 % of
    max(|value|, 0.05); the force fit gets the thrust's information on those as prior rows
    (:func:`thrust_prior`) and fits the others with the forces alone.

    Returns:
        (table, info): the fitted w_T table and a dict with the per-sample ``eps_star`` and ``w_T`` of
        the inversion, ``weight`` (dT/dw_T)^2 and thrust ``residual`` of every sample fitted, per knot
        ``stderr`` and ``identified``, ``used`` (samples fitted), ``inverted`` (samples whose inversion
        gave -1 < w_T < 1) and the ``excluded`` counts by reason.
    """
    prop = ship.propeller
    D_P, rho = float(prop.D_P), float(ship.rho)
    ok, excluded = _thrust_samples(campaign, 0.1 * float(ship.u_ref) if min_speed is None else min_speed)
    u, n, T = campaign.u[ok], campaign.n[ok], campaign.T_P[ok]
    eps_star, w_inv, inv = _inverted(prop.C_T, u, n, T, rho, D_P)
    knots = np.asarray(layout.knots)
    basis = np.asarray(jax.jacfwd(lambda v: Table(knots=knots, values=v)(jnp.asarray(eps_star)))(jnp.asarray(layout.values)))
    names = [Parameter("w_T", float(k)) for k in layout.knots]
    D = np.zeros((0, len(names)))
    for a, b, c in ParameterIndex(names).smoothness_rows():
        row = np.zeros(len(names))
        row[[a, b, c]] += (1.0, -2.0, 1.0)
        D = np.vstack([D, row])
    # in the units of the force fit: thrust residuals over the spread of the measured thrust
    fit = _ThrustFit(prop.C_T, basis, u, n, T, rho, D_P, scale=max(float(np.var(T)), 1e-300), P=smoothness**2 * D.T @ D)
    theta0 = np.asarray(layout.values, float)
    theta = fit.start(inv, w_inv, theta0)
    theta, r, slope, A, G = fit.gauss_newton(np.minimum(theta, W_MAX), theta0)
    dof = max(T.size - len(names), 1)
    s2 = float(r @ r) / fit.scale / dof
    A_inv = np.linalg.inv(A)
    stderr = np.sqrt(np.clip(np.diag(A_inv) * s2, 0, None))
    # the share of a knot's value that comes from the pull towards the start rather than from data
    shrinkage = fit.ridge * np.abs(A_inv).sum(axis=1)  # d(value)/d(start values), summed over the knots
    stderr = np.where((np.diag(G) > 0) & (shrinkage < 0.01), stderr, np.inf)
    info = {
        "eps_star": eps_star[inv],
        "w_T": w_inv[inv],
        "weight": slope**2,
        "residual": r,
        "stderr": stderr,
        "identified": identifiable(stderr, theta),
        "information": G,
        "used": int(T.size),
        "inverted": int(inv.sum()),
        "excluded": {k: v for k, v in excluded.items() if v},
    }
    return Table(knots=knots, values=np.asarray(theta)), info


def _thrust_samples(campaign: Campaign, min_speed: float):
    """(the samples fitted, the counts left out by reason): T_P measured, n != 0 and |u| >= ``min_speed``."""
    u, n, T = campaign.u, campaign.n, campaign.T_P
    measured = np.isfinite(T)
    excluded = {
        "T_P not measured": int((~measured).sum()),
        "n = 0 (no loading angle to solve for)": int((measured & (n == 0)).sum()),
        f"|u| < {min_speed:.3g} m/s (w_T does not change the thrust near bollard pull)": int(
            (measured & (n != 0) & (np.abs(u) < min_speed)).sum()
        ),
    }
    return measured & (n != 0) & (np.abs(u) >= min_speed), excluded


def _inverted(C_T, u, n, T, rho, D_P):
    """(eps*, w_T solved per sample from (4.1), the samples solved with -1 < w_T < 1)."""
    nD = 0.7 * np.pi * n * D_P
    eps_star = np.arctan2(u, nD)
    target = T / (np.pi / 8 * rho * D_P**2 * nD**2)
    # grid inside the quadrant of eps*: eps in (lo, lo + 90 deg)
    lo = np.floor(eps_star / (np.pi / 2)) * (np.pi / 2)
    # padded to a bucketed length (padding: a sample at eps* = 45 deg with target 1): one compilation
    # for campaigns and ukc of nearby sizes
    pad = bucket(u.size) - u.size
    padded = [np.concatenate([a, np.full(pad, f)]) for a, f in ((lo, 0.0), (eps_star, np.pi / 4), (target, 1.0))]
    eps, solved = (np.asarray(a)[: u.size] for a in _thrust_identity_roots(C_T, *padded, _ROOT_GRID))
    w_inv = np.where(solved, 1.0 - np.tan(eps) * nD / u, np.nan)
    return eps_star, w_inv, solved & (np.abs(w_inv) < 1)


class _ThrustFit:
    """The fit of the w_T table's values (``basis``: d w_T(eps*) / d values per sample) to the thrust."""

    def __init__(self, C_T, basis, u, n, T, rho, D_P, *, scale, P):
        self.C_T, self.basis, self.u, self.n, self.T, self.rho, self.D_P = C_T, basis, u, n, T, rho, D_P
        self.scale, self.P, self.ridge = scale, P, None
        self.args = (jnp.asarray(u), jnp.asarray(n), rho, D_P)

    def start(self, inv, w_inv, theta0):
        """The inversion's weighted least squares (weights (dT/dw_T)^2 at the start table, then at the fitted
        one); sets the ridge, 1e-6 of the best-informed knot's weight."""
        B, theta = self.basis[inv], theta0
        for _ in range(2):
            slope = np.asarray(
                _thrust_and_slope(self.C_T, jnp.asarray(B @ theta), self.u[inv], self.n[inv], self.rho, self.D_P)[1]
            )
            wn = slope**2 / self.scale
            G = B.T @ (wn[:, None] * B)
            self.ridge = 1e-6 * max(float(np.max(np.diag(G))), 1e-300)
            theta = np.linalg.solve(G + self.P + self.ridge * np.eye(theta0.size), B.T @ (wn * w_inv[inv]) + self.ridge * theta0)
        return theta

    def objective(self, th, theta0):
        T_model, slope = (np.asarray(a) for a in _thrust_and_slope(self.C_T, jnp.asarray(self.basis @ th), *self.args))
        r = T_model - self.T
        return float(r @ r) / self.scale + float(th @ self.P @ th) + self.ridge * float((th - theta0) @ (th - theta0)), r, slope

    def normal_matrix(self, slope):
        J = slope[:, None] * self.basis
        return J, J.T @ J / self.scale + self.P + self.ridge * np.eye(self.basis.shape[1])

    def gauss_newton(self, theta, theta0):
        """Gauss-Newton on the thrust residuals of every sample (no inversion, nothing cut off), the step
        halved until the objective falls, the knots below :data:`W_MAX`: (theta, residuals, dT/dw_T, the
        normal matrix, the data's information)."""
        f, r, slope = self.objective(theta, theta0)
        for _ in range(GN_ITERATIONS):
            J, A = self.normal_matrix(slope)
            step = -np.linalg.solve(A, J.T @ r / self.scale + self.P @ theta + self.ridge * (theta - theta0))
            for _halving in range(20):
                trial = np.minimum(theta + step, W_MAX)
                f_new, r_new, slope_new = self.objective(trial, theta0)
                if f_new <= f:
                    break
                step = step / 2
            else:
                break
            done = f - f_new <= 1e-10 * max(f, 1e-300)
            theta, f, r, slope = trial, f_new, r_new, slope_new
            if done:
                break
        J, A = self.normal_matrix(slope)
        return theta, r, slope, A, J.T @ J / self.scale


def informed(info: dict) -> np.ndarray:
    """Per w_T knot, whether the thrust fit informs it (a finite standard error in ``info`` of
    :func:`wake_from_thrust`: less than 1 % of its value from the pull towards the start)."""
    return np.isfinite(np.asarray(info["stderr"], float))


def thrust_prior(table: Table, info: dict, w_T_index) -> tuple:
    """The prior rows of the force fit from the thrust (``prior`` of :class:`rudderjax.calibration.Problem`):
    ``(idx, U, mu)`` with ``U^T U`` the thrust's information on the knots it informs (a finite standard
    error: the data, not the pull towards the start, set them; ``info["information"]`` of
    :func:`wake_from_thrust`, in the force fit's units: thrust residuals over the spread of the measured
    thrust, as the force rows are over the spread of each force) and ``mu`` the thrust fit's values there.
    Every informed knot, not only those it identifies to 5 %: a knot the thrust knows to +-0.03 must not
    be free for the forces to push to the bound 1 (the HMRI KVLCC2 runs' w_T at 15 deg did, from 0.39).

    The force fit then moves those knots as far as the forces and the thrust together support, instead of
    holding them at the thrust's values: a held knot is known only to its thrust standard error, and at low
    noise the forces resolve that error, which zeta(eps*), nearly confounded with w_T(eps*), then absorbed
    (docs/validation.md, "False alarms on effect-free controls")."""
    ok = informed(info)
    idx = np.asarray(w_T_index)[ok]
    if not ok.any():
        return idx, np.zeros((0, 0)), np.zeros(0)
    G = np.asarray(info["information"])[np.ix_(ok, ok)]
    G = 0.5 * (G + G.T)
    U = np.linalg.cholesky(G + 1e-12 * max(float(np.max(np.diag(G))), 1e-300) * np.eye(ok.sum())).T
    return idx, U, np.asarray(table.values, float)[ok]
