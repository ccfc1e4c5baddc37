"""Calibration: fit every coefficient table and scalar to a captive-test campaign.

The fit, per under-keel clearance (one coefficient set per ukc):

1. **Knot layout.** Every table of the start set is refined onto the union of its own knots and a
   uniform grid every ``knot_step_deg`` (:func:`rudderjax.sensitivity.refine_tables`); the values at
   those knots, eta and delta0 are the parameters. ``start="null"`` puts the plain model on that
   layout (constant K_m = 0.6, zeta = 1, w_T = 0, one k_H = 0.5, no uplift, no torque terms,
   eta = D_P/b, delta0 = 0): a deliberately poor start.
2. **w_T from the thrust identity** where the campaign has ``T_P``: (4.1) is solved for the
   loading angle eps of every sample with the propeller's C_T(eps) (:func:`wake_from_thrust`), which
   gives w_T = 1 - tan(eps) 0.7 pi n D_P / u per sample; the w_T(eps*) table is the weighted least
   squares fit of those values (weights (dT/dw_T)^2, so a sample counts by how much its thrust says
   about w_T) and is then held fixed. Without ``T_P`` w_T is fitted with the forces.
3. **Staged Levenberg-Marquardt** (:data:`SCHEDULES`). Default "graduated": the longitudinal and
   lateral inflow sets tied into one shared set, fitted to all samples with the smoothness weight
   x100, then x10, then x1 (a stiff pass finds the overall shape of every table, later passes let
   the data sharpen it), then a joint refinement with the two sets apart. "paper" first runs the
   paper's order -- bollard pull -> K_m(delta), delta0; quadrant 1 -> zeta, eta, k_H, w_T; quadrant
   4 -> uplift; quadrants 2 and 3 -> zeta, k_H, w_T; torque -> the torque tables -- each stage on
   the samples that inform it (and those of the stages before), then the graduated passes.
   Measured: "graduated" reaches the same loss from the null model as from the truth on every
   synthetic campaign tried; the paper's order sometimes stops in a worse minimum.
4. **Second start.** The whole fit is repeated from a second start (the ship's coefficients if the
   first was the null model, the null model otherwise). The lower loss is kept, and the result says
   whether both reached the same loss (``same_loss``); if not, the report says so: no silent local
   minimum.

Residuals are (model - measured) / sd(measured) per component over the fitting samples; a sample
whose component was not measured is left out of that component. Constraints by reparameterisation:
K_m and eta in (0, 1) by a sigmoid; zeta, k_Hv, k_Hr > 0 by a softplus; w_T < 1 as 1 - softplus;
uplift, delta0 and the torque tables free. A smoothness penalty ``smoothness`` x (second difference
of neighbouring knot values) is added for every periodic table, and an optional Huber loss
(``huber``: the normalised residual beyond which a sample counts linearly) guards against outliers.

Uncertainty: standard errors from the Gauss-Newton approximation s^2 (J^T J + R^T R)^-1 at the
optimum (J the data Jacobian in the natural parameters, R the smoothness rows, s^2 the residual
variance). A value is *identifiable* when its standard error is below 5 % of max(|value|, 0.05);
values with no data gradient at all (e.g. a torque table the chosen torque model does not use, or a
knot no sample reaches) are reported with their reason.

Every Jacobian comes from forward-mode derivatives of one compiled residual function per campaign
size with respect to the looked-up table values (:class:`_Probes`: about a dozen passes, whatever the
number of knots), assembled into a sparse matrix. The samples are padded to a common length across
ukc and stages, with zero weight, and the Jacobian's and the thrust identity's arrays to lengths
bucketed by powers of two, so a fit compiles its residual, its Jacobian and its thrust identity
once whatever the number of stages, starts and ukc (a pattern in another bucket compiles again).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import functools
import hashlib
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy import linalg, sparse
from threadpoolctl import threadpool_limits

from .campaign import FORCES, Campaign
from .coefficients import Coefficients, CoefficientsByUKC, null_coefficients
from .kinematics import apparent_loading_angle, drift_angle, quadrant, yaw_angle
from .model import _model_forces, _model_inflow, evaluate, select_coefficients
from .propeller import thrust
from .sensitivity import _parameter_groups, _paths, _table_of, parameters, refine_tables, with_parameters
from .ship import Ship
from .tables import Table

__all__ = [
    "Stage",
    "STAGES",
    "SCHEDULES",
    "FitResult",
    "CampaignFit",
    "heldout_mask",
    "regression_stats",
    "relayout",
    "start_coefficients",
    "wake_from_thrust",
    "fit_ukc",
    "fit_campaign",
    "torque_tables_used",
]

_SIGMOID = ("K_m", "eta")
_SOFTPLUS = ("zeta", "k_Hv", "k_Hr")
_BOLLARD_DEG = 5.0  # |eps*| (or |180 - |eps*||) below which a sample counts as bollard pull


@dataclasses.dataclass(frozen=True)
class Stage:
    """One stage of the staged fit: the parameters it frees, the samples and components it fits them on.

    Attributes:
        name: short name used in reports.
        samples: sample groups, any of "bollard" (|eps*| or 180 deg - |eps*| below 5 deg), "Q1",
            "Q2", "Q3", "Q4" (quadrants of (u, n)), or "all".
        free: glob patterns on the coefficient names (e.g. "*.K_m", "torque.*", "w_T", "*").
        components: the force components whose residuals the stage fits.
        tied: move each longitudinal inflow coefficient together with its lateral counterpart (one
            shared inflow set): the lateral force, much the larger, fixes the shared shape first.
        smoothing: multiplier on the smoothness weight in this stage (graduated smoothing: a stiff
            first pass finds the overall shape of every table, later passes let the data sharpen it).
    """

    name: str
    samples: tuple
    free: tuple
    components: tuple = ("F_X", "F_Y")
    tied: bool = True
    smoothing: float = 1.0


_STIFF = 100.0
_GRADUATED = (
    Stage("shared set, smoothness x100", ("all",), ("*",), FORCES, smoothing=_STIFF),
    Stage("shared set, smoothness x10", ("all",), ("*",), FORCES, smoothing=10.0),
    Stage("shared set", ("all",), ("*",), FORCES),
    Stage("joint: longitudinal and lateral sets apart", ("all",), ("*",), FORCES, tied=False),
)
# The paper's order (sec. 4-5). Each stage keeps the samples of the stages before it, so that a
# table shared by several quadrants (K_m(delta) is used everywhere) is not pulled away from what the
# earlier samples fixed; it runs with stiff smoothing and is followed by the graduated passes.
_PAPER = (
    Stage("bollard pull: K_m(delta), delta0", ("bollard",), ("*.K_m", "*.delta0"), smoothing=_STIFF),
    Stage(
        "quadrant 1: zeta, eta, k_Hv, k_Hr, w_T",
        ("bollard", "Q1"),
        ("*.zeta", "*.eta", "*.k_Hv", "*.k_Hr", "w_T"),
        smoothing=_STIFF,
    ),
    Stage("quadrant 4: vortex-ring uplift", ("bollard", "Q1", "Q4"), ("*.uplift",), smoothing=_STIFF),
    Stage("quadrants 2 and 3: zeta, k_Hv, k_Hr, w_T", ("all",), ("*.zeta", "*.k_Hv", "*.k_Hr", "w_T"), smoothing=_STIFF),
    Stage("torque tables", ("all",), ("torque.*",), ("F_Q",), smoothing=_STIFF),
)
SCHEDULES = {
    "graduated": _GRADUATED,
    "paper": _PAPER + _GRADUATED,
    "joint": _GRADUATED[-1:],
}
"""Fit schedules (sequences of :class:`Stage`). Measured on synthetic KCS campaigns (README,
"Calibration"): "graduated" (stiff-to-final smoothing on a shared longitudinal/lateral set, then the
sets apart) reaches the same loss from the null model as from the true coefficients; "paper" (the
paper's quadrant order first) and "joint" (everything at once) can stop in a worse local minimum,
which the second start then reports."""
STAGES = SCHEDULES["graduated"]

_TORQUE_TABLES = {
    "2.9": (),
    "5.3": ("c_P_eps", "F_Q_beta", "F_Q_gamma"),
    "5.12": ("c_P_alpha", "F_Q_beta", "F_Q_gamma", "F_Q_eps"),  # (5.12) keeps the drift and yaw terms of (5.3)
    "combined": ("c_P_eps", "c_P_alpha", "F_Q_beta", "F_Q_gamma", "F_Q_eps"),
}


def torque_tables_used(torque_model: str) -> tuple:
    """Names of the torque tables that enter the chosen torque model."""
    return tuple(f"torque.{t}" for t in _TORQUE_TABLES[torque_model])


def _hash(seed, tid):
    return int(hashlib.sha256(f"{seed}:{tid}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF


def heldout_mask(campaign: Campaign, fraction: float = 0.2, seed: int = 0, *, by_type: bool = False) -> np.ndarray:
    """Samples of the held-out tests, whole tests only.

    A test is held out when the hash of (seed, test_id) falls below ``fraction``. With ``by_type``,
    the split is stratified instead: within each test type (and ukc), the ceil(fraction x count)
    tests with the lowest hashes are held out, so that every kind of test is represented.
    """
    out = np.zeros(len(campaign), bool)
    if not by_type:
        for tid in np.unique(campaign.test_id):
            if _hash(seed, tid) < fraction:
                out[campaign.test_id == tid] = True
        return out
    keys = {}
    for tid, tt, u in zip(campaign.test_id, campaign.test_type, campaign.ukc):
        keys.setdefault((tt, float(u)), set()).add(tid)
    for tids in keys.values():
        tids = sorted(tids, key=lambda t: _hash(seed, t))
        n_out = min(int(np.ceil(fraction * len(tids))), len(tids) - 1) if fraction > 0 else 0  # a type's only test is fitted
        for tid in tids[:n_out]:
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


# ------------------------------------------------------------------------------------------
# parameter layout and transforms


def relayout(layout: Coefficients, source: Coefficients) -> Coefficients:
    """``layout``'s knots with ``source``'s values (each source table evaluated at the layout's knots)."""
    values = []
    for name, get in _paths(layout):
        t = _table_of(layout, name)
        values.append(jnp.asarray(get(source)) if t is None else jnp.asarray(_table_of(source, name)(jnp.asarray(t.knots))))
    return with_parameters(layout, values)


def start_coefficients(ship: Ship, start=None, *, ukc: float = 1.0, knot_step_deg: float = 15.0) -> Coefficients:
    """The start set of a fit on its knot layout: ``None`` the ship's set, ``"null"`` the plain model, or a set."""
    if isinstance(start, str):
        if start != "null":
            raise ValueError(f"start must be None, 'null' or a coefficient set, got {start!r}")
        layout = refine_tables(select_coefficients(ship.coefficients, ukc), knot_step_deg)
        return relayout(layout, null_coefficients(eta=float(ship.propeller.D_P / ship.rudder.height)))
    c = ship.coefficients if start is None else start
    return refine_tables(select_coefficients(c, ukc if isinstance(c, CoefficientsByUKC) else None), knot_step_deg)


def _field(name):
    return name.split("@")[0].split(".")[-1]


def _transforms(names):
    """Per parameter: 0 free, 1 sigmoid (0, 1), 2 softplus (> 0), 3 one minus softplus (< 1)."""
    return np.asarray(
        [1 if _field(n) in _SIGMOID else 2 if _field(n) in _SOFTPLUS else 3 if _field(n) == "w_T" else 0 for n in names]
    )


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


def _matches(names, patterns):
    return np.asarray([any(fnmatch.fnmatchcase(n.split("@")[0], p) for p in patterns) for n in names])


# ------------------------------------------------------------------------------------------
# w_T from the thrust identity (4.1)


@jax.jit
def _dthrust_dwake(curve, w_T, u, n, rho, D_P):
    """dT_P/dw_T per sample, (4.1); compiled once, not per call of :func:`wake_from_thrust`."""
    return jax.vmap(jax.grad(lambda w, uu, nn: thrust(curve, uu, nn, rho=rho, D_P=D_P, w_T=w)))(w_T, u, n)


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
    w_T = 1 - tan(eps) 0.7 pi n D_P / u. Solutions outside -1 < w_T < 1 are left out (counted).
    The table on ``layout``'s knots is the weighted least-squares fit of those values, weights
    (dT/dw_T)^2 at the current table (two passes), with the smoothness penalty of the force fit and a
    weak pull (1e-6 of the best-informed knot's weight) towards ``layout``'s values, so that a knot
    the thrust does not inform keeps its start value. A knot is *identified by the thrust* when less
    than 1 % of its value comes from that pull and its standard error is below 5 % of
    max(|value|, 0.05); the force fit holds those and fits the others.

    Returns:
        (table, info): the fitted w_T table and a dict with the per-sample ``eps_star``, ``w_T``,
        ``weight``, per knot ``stderr`` and ``identified``, ``used`` and the ``excluded`` counts by reason.
    """
    prop = ship.propeller
    D_P, rho = float(prop.D_P), float(ship.rho)
    u, n, T = campaign.u, campaign.n, campaign.T_P
    min_speed = 0.1 * float(ship.u_ref) if min_speed is None else min_speed
    measured = np.isfinite(T)
    excluded = {
        "T_P not measured": int((~measured).sum()),
        "n = 0 (no loading angle to solve for)": int((measured & (n == 0)).sum()),
        f"|u| < {min_speed:.3g} m/s (w_T does not change the thrust near bollard pull)": int(
            (measured & (n != 0) & (np.abs(u) < min_speed)).sum()
        ),
    }
    ok = measured & (n != 0) & (np.abs(u) >= min_speed)
    u, n, T = u[ok], n[ok], T[ok]
    nD = 0.7 * np.pi * n * D_P
    eps_star = np.arctan2(u, nD)
    target = T / (np.pi / 8 * rho * D_P**2 * nD**2)
    # grid inside the quadrant of eps*: eps in (lo, lo + 90 deg)
    lo = np.floor(eps_star / (np.pi / 2)) * (np.pi / 2)
    # padded to a bucketed length (padding: a sample at eps* = 45 deg with target 1): one compilation
    # for campaigns and ukc of nearby sizes
    pad = _bucket(u.size) - u.size
    padded = [np.concatenate([a, np.full(pad, f)]) for a, f in ((lo, 0.0), (eps_star, np.pi / 4), (target, 1.0))]
    eps, solved = (np.asarray(a)[: u.size] for a in _thrust_identity_roots(prop.C_T, *padded, _ROOT_GRID))
    w_T = np.where(solved, 1.0 - np.tan(eps) * nD / u, np.nan)
    excluded["no root of (4.1) in the quadrant of eps*"] = int((~solved).sum())
    excluded["solution of (4.1) outside -1 < w_T < 1"] = int((solved & ~(np.abs(w_T) < 1)).sum())
    keep = solved & (np.abs(w_T) < 1)
    u, n, eps_star, w_T = u[keep], n[keep], eps_star[keep], w_T[keep]
    knots = np.asarray(layout.knots)
    basis = np.asarray(jax.jacfwd(lambda v: Table(knots=knots, values=v)(jnp.asarray(eps_star)))(jnp.asarray(layout.values)))
    names = [f"w_T@{k:+.0f}deg" for k in layout.knots_deg()]
    D = np.zeros((0, len(names)))
    for a, b, c in _smoothness_rows(names):
        row = np.zeros(len(names))
        row[[a, b, c]] += (1.0, -2.0, 1.0)
        D = np.vstack([D, row])
    theta0 = np.asarray(layout.values, float)
    theta = theta0
    for _ in range(2):  # weights at the start table, then at the fitted one
        weight = np.asarray(_dthrust_dwake(prop.C_T, jnp.asarray(basis @ theta), jnp.asarray(u), jnp.asarray(n), rho, D_P)) ** 2
        # in the units of the force fit: thrust residuals over the spread of the measured thrust
        wn = weight / max(float(np.var(T)), 1e-300)
        G = basis.T @ (wn[:, None] * basis)
        ridge = 1e-6 * max(float(np.max(np.diag(G))), 1e-300)
        A = G + smoothness**2 * D.T @ D + ridge * np.eye(len(names))
        theta = np.linalg.solve(A, basis.T @ (wn * w_T) + ridge * theta0)
    res = w_T - basis @ theta
    dof = max(w_T.size - len(names), 1)
    s2 = float(np.sum(wn * res**2)) / dof
    A_inv = np.linalg.inv(A)
    stderr = np.sqrt(np.clip(np.diag(A_inv) * s2, 0, None))
    # the share of a knot's value that comes from the pull towards the start rather than from data
    shrinkage = ridge * np.abs(A_inv).sum(axis=1)  # d(value)/d(start values), summed over the knots
    stderr = np.where((np.diag(G) > 0) & (shrinkage < 0.01), stderr, np.inf)
    info = {
        "eps_star": eps_star,
        "w_T": w_T,
        "weight": weight,
        "stderr": stderr,
        "identified": stderr < 0.05 * np.maximum(np.abs(theta), 0.05),
        "used": int(w_T.size),
        "excluded": {k: v for k, v in excluded.items() if v},
    }
    return Table(knots=knots, values=np.asarray(theta)), info


# ------------------------------------------------------------------------------------------
# the fit


@dataclasses.dataclass
class FitResult:
    """A fitted coefficient set with its uncertainty and statistics (one ukc).

    Attributes:
        coefficients: the fitted set (on the fit's knot layout).
        names, theta, stderr: parameter names (``table@knot``), fitted values, Gauss-Newton standard errors.
        identifiable: per parameter, stderr < 5 % of max(|value|, 0.05).
        reasons: per parameter not identifiable, why ("no data gradient", "not used by torque model ...",
            "fixed by the thrust identity", "standard error ...").
        loss: final loss (sum of squared normalised residuals plus the smoothness penalty).
        stages: per start, per stage: name, loss after it, iterations.
        starts: per start: its name and final loss; same_loss: whether they agree (relative 1e-3).
        stats_fit, stats_heldout: :func:`regression_stats` per component, fitting and held-out samples.
        counts: samples used per component and those not measured; excluded: other exclusions by reason.
        wake: how w_T was obtained ("thrust identity" or "fitted") and the thrust-identity details.
        predicted: (F_X, F_Y, F_Q) modelled at every sample of this ukc (NaN-free), for plots.
        mask: the samples of this ukc in the campaign; heldout: which of those are held out.
        seconds: wall time of the fit.
    """

    coefficients: Coefficients
    names: list
    theta: np.ndarray
    stderr: np.ndarray
    identifiable: np.ndarray
    reasons: dict
    loss: float
    iterations: int
    converged: bool
    stages: list
    starts: list
    same_loss: bool
    stats_fit: dict
    stats_heldout: dict
    counts: dict
    excluded: dict
    wake: dict
    predicted: np.ndarray
    mask: np.ndarray
    heldout: np.ndarray
    seconds: float


def _arrays(campaign: Campaign, mask, length):
    """Padded operating points, measurements and weights of the samples in ``mask``."""
    sub = campaign.select(mask)
    m = len(sub)
    pad = length - m

    def padded(x, fill):
        return np.concatenate([np.asarray(x, float), np.full(pad, fill)])

    pts = np.stack(
        [padded(sub.u, 1.0), padded(sub.v, 0.0), padded(sub.r, 0.0), padded(sub.n, 1.0), padded(np.deg2rad(sub.delta), 0.0)]
    )
    meas = np.stack([padded(getattr(sub, k), np.nan) for k in FORCES])
    w = np.isfinite(meas).astype(float)
    return pts, np.where(np.isfinite(meas), meas, 0.0), w, sub


def _stage_mask(groups, u, n, D_P):
    e = np.asarray(apparent_loading_angle(jnp.asarray(u), jnp.asarray(n), D_P=D_P))
    q = np.asarray(quadrant(jnp.asarray(u), jnp.asarray(n)))
    masks = {
        "bollard": (np.abs(e) < np.deg2rad(_BOLLARD_DEG)) | (np.pi - np.abs(e) < np.deg2rad(_BOLLARD_DEG)),
        **{f"Q{k}": q == k for k in (1, 2, 3, 4)},
        "all": np.ones(u.shape, bool),
    }
    out = np.zeros(u.shape, bool)
    for g in groups:
        out |= masks[g]
    return out


_COMPILED: dict = {}  # problem key -> (model, residuals, dense Jacobian, probe pass), jitted
_COMPILED_MAX = 16


def _problem_key(ship, layout, torque_model, smoothness, huber):
    """What the compiled functions of a :class:`_Problem` depend on: the ship's structure and values
    (they are constants of the programs), the layout's structure (its values are parameters), the
    torque model, the smoothness weight and the Huber threshold."""
    leaves, treedef = jax.tree_util.tree_flatten(ship)
    digest = hashlib.sha256()
    for leaf in leaves:
        a = np.asarray(leaf)
        digest.update(f"{a.dtype}{a.shape}".encode())
        digest.update(a.tobytes())
    return (treedef, digest.hexdigest(), jax.tree_util.tree_structure(layout), torque_model, float(smoothness), huber)


class _Problem:
    """The compiled residual and Jacobian of one ship, layout and torque model (shared by ukc and stages)."""

    def __init__(self, ship, layout, *, torque_model, smoothness, huber):
        self.layout = layout
        theta0, self.names, self.rebuild = parameters(layout)
        self.kind = _transforms(self.names)
        self.smooth = _smoothness_rows(self.names)
        kind, smooth, rebuild = jnp.asarray(self.kind), self.smooth, self.rebuild

        groups = list(_parameter_groups(self.names))  # the probes: one per table or scalar

        def model(z, pts):
            out = evaluate(ship, rebuild(_forward(z, kind)), *pts, torque_model=torque_model)
            return jnp.stack([out.F_X, out.F_Y, out.F_Q])

        def rows_of(F, meas, w, scale):
            r = (F - meas) / scale[:, None] * w
            if huber is not None:  # sqrt of the Huber loss, sign kept: least squares on it is Huber
                a = jnp.abs(r)
                tail = jnp.sign(r) * jnp.sqrt(jnp.maximum(2 * huber * a - huber * huber, huber * huber))
                r = jnp.where(a <= huber, r, tail)  # no sqrt at r = 0, where its derivative is not finite
            return r

        def residuals(z, pts, meas, w, scale, smooth_factor):
            theta = _forward(z, kind)
            r = rows_of(model(z, pts), meas, w, scale)
            reg = (
                smoothness * smooth_factor * (theta[smooth[:, 0]] - 2 * theta[smooth[:, 1]] + theta[smooth[:, 2]])
                if smooth.size
                else jnp.zeros(0)
            )
            return jnp.concatenate([r.ravel(), reg])

        def probed(z, seeds, fixed, pts, meas, w, scale, _smooth_factor):
            # One forward-mode pass per group of probes (a table shifted by one everywhere, or a
            # scalar), in the natural parameters; the probes of a group feed disjoint components.
            # The tangents enter as the probes' shifts (Table.shift), after the interpolation: the
            # table values carry none, so no pass carries a tangent through the lookups. The model
            # is differentiated in two parts, cut at the inflow velocities (u_R, v_R of each set):
            # the passes of the probes before the cut (w_T, K_m, zeta, uplift, eta, k_Hv, k_Hr) give
            # the velocities' tangents, and go on through the rest of the model (flow angles, open
            # water, forces, torque) as two passes only, the rows' derivatives along u_R and v_R
            # (chain rule, per sample); the probes after the cut (delta0, the torque tables) have
            # passes of the second part alone.
            seeds_in, seeds_out = seeds
            c = rebuild(_forward(z, kind))
            s0 = jnp.zeros(len(groups))
            p, vel = _model_inflow(ship, c, *pts)

            def inflow(s):
                return _model_inflow(ship, _shifted(c, groups, s), *pts)[1]

            def rows(vel, s):
                out = _model_forces(ship, _shifted(c, groups, s), p, vel, torque_model)
                return rows_of(jnp.stack([out.F_X, out.F_Y, out.F_Q]), meas, w, scale), out.flow_y.alpha

            (ux, vx), (uy, vy) = jax.vmap(lambda t: jax.jvp(inflow, (s0,), (t,))[1])(seeds_in.T)
            # the passes of the second part: along u_R (both sets), along v_R (both sets), then one
            # per column of seeds_out (velocities held)
            n_out = seeds_out.shape[1]
            unit = jnp.zeros((2 + n_out, 2)).at[0, 0].set(1.0).at[1, 1].set(1.0)
            t_u, t_v = (jnp.broadcast_to(unit[:, j : j + 1], (2 + n_out, p.u.size)) for j in (0, 1))
            t_vel = ((t_u, t_v), (t_u, t_v))
            t_s = jnp.concatenate([jnp.zeros((2, len(groups))), seeds_out.T])
            outward = jax.vmap(lambda tv, ts: jax.jvp(rows, (vel, s0), (tv, ts)), out_axes=((None, None), (0, 0)))
            (_, alpha), (d, _) = outward(t_vel, t_s)
            # rows 0 (F_X) come from the longitudinal set's velocities, rows 1-2 (F_Y, F_Q) from the lateral set's
            du, dv = jnp.stack([ux, uy, uy], axis=1), jnp.stack([vx, vy, vy], axis=1)
            g = jnp.concatenate([d[0] * du + d[1] * dv, d[2:]])
            dtheta_dz = jax.vmap(jax.grad(_forward))(z, kind)
            # the CSC data of the entries whose weights are fixed (data arguments), in one gather
            gi, wgt, col = fixed
            data = jnp.concatenate([g.ravel(), jnp.zeros(1, g.dtype)])[gi] * wgt * dtheta_dz[col]
            return data, g, alpha, dtheta_dz

        self.ship = ship
        self.smoothness = smoothness
        # the compiled functions are shared by every problem of the same ship (its values), layout
        # structure, torque model and loss: a second fit in the same process does not compile again
        key = _problem_key(ship, layout, torque_model, smoothness, huber)
        functions = _COMPILED.pop(key, None) or (
            jax.jit(model),
            jax.jit(residuals),
            jax.jit(jax.jacfwd(residuals)),
            jax.jit(probed),
        )
        _COMPILED[key] = functions  # most recently used last
        while len(_COMPILED) > _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        self.model, self.residuals, self.jacobian_dense, self._probed = functions
        self.forward = lambda z: np.asarray(_forward(jnp.asarray(z), kind))
        self.inverse = lambda theta: _inverse(theta, self.kind)
        self.pattern = None
        self.trace = None  # a list to record (seconds since the start of each LM run, loss) per accepted step

    def set_pattern(self, pts, columns):
        """Prepare the Jacobian for the operating points ``pts`` (5 x N): only ``columns`` (bool) are computed."""
        S = _sparsity(self.names, self.layout, pts, self.ship, self.smooth)
        S[:, ~np.asarray(columns, bool)] = False
        self.pattern = _Probes(self.names, self.layout, pts, self.ship, self.smooth, S)

    def jacobian_sparse(self, z, *args) -> sparse.csc_matrix:
        """The residual Jacobian (rows x parameters) in z, sparse (CSC), from the probes of
        :class:`_Probes`; columns outside the pattern's ``columns`` are zero."""
        pr = self.pattern
        data, g, alpha, dtheta_dz = self._probed(jnp.asarray(z), pr.seeds, pr.fixed, *args)
        return pr.assemble(np.array(data), g, alpha, np.asarray(dtheta_dz), float(args[-1]), self.smoothness)

    def jacobian(self, z, *args) -> np.ndarray:
        """:meth:`jacobian_sparse` as a dense array."""
        return self.jacobian_sparse(z, *args).toarray()


class _Probes:
    """The Jacobian from the derivatives of the residuals with respect to the looked-up values.

    A table enters the model through one lookup per sample, f(x) = sum_k v_k phi_k(x) with the hat
    functions phi_k of its knots (sum_k phi_k = 1), so d r_i / d v_k = phi_k(x_i) g_i, where g_i is
    the derivative of r_i with respect to the looked-up value: the forward-mode derivative along a
    shift of the whole table by one, seeded as the table's ``shift`` (added after the interpolation,
    so that no tangent goes through the lookups: 1.3-1.5x faster than seeding the table's values).
    A scalar (eta, delta0) is its own probe. Probes that feed disjoint force components (a
    longitudinal table, which reaches F_X only, with its lateral counterpart, which reaches F_Y and
    F_Q) share one forward pass, among the probes before the model's cut at the inflow velocities
    and among those after it (the two kinds of pass differ, see :class:`_Problem`): 13 passes for
    the full model (11 with torque model 5.3), where a colouring of single knot values (columns
    that share no row, one pass per colour) needed 30. The arguments
    (delta, eps*, beta, gamma) are data, so the hat weights and the matrix positions are computed
    once per pattern; c_P(alpha) is looked up at the model's alpha, returned by each pass. The
    smoothness rows are linear in the parameters and are written directly.
    """

    def __init__(self, names, layout, pts, ship, smooth, S):
        N = np.shape(pts)[1]
        self.N, self.shape = N, S.shape
        cols, rows = np.nonzero(S.T)  # column by column: the index arrays of a CSC matrix
        self.rows = rows
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=S.shape[1]))])
        self.keys = cols * S.shape[0] + rows  # sorted
        self.fitted = S.any(axis=0)
        args = _table_arguments(pts, ship)
        groups = _parameter_groups(names)
        row = {g: i for i, g in enumerate(groups)}
        probes = [(g, idx) for g, idx in groups.items() if self.fitted[idx].any()]
        # greedy: a probe joins the first pass whose components it does not share; the probes
        # before the cut at the inflow velocities (see _Problem) and those after it have passes apart,
        # each set padded to a multiple of 4 (one compilation for nearby pass counts)
        passes, counts, widths = {}, [], []
        for before in (True, False):
            offset = sum(widths)
            used = []
            for g, _ in probes:
                if _before_inflow_cut(g) != before:
                    continue
                comps = set(_components(g))
                for k, taken in enumerate(used):
                    if not taken & comps:
                        taken |= comps
                        passes[g] = offset + k
                        break
                else:
                    used.append(set(comps))
                    passes[g] = offset + len(used) - 1
            counts.append(len(used))
            widths.append(max(4, -(-len(used) // 4) * 4))
        seeds = np.zeros((len(groups), sum(widths)))  # probe (its shift) x pass
        fixed, self.moving = [], []
        for g, idx in probes:
            k = passes[g]
            seeds[row[g], k] = 1.0
            comps = _components(g)
            idx = np.asarray(idx)
            if len(idx) == 1 and "@" not in names[idx[0]]:  # a scalar
                j, wgt = np.zeros((1, N), int), np.ones((1, N))
            elif (argument := _TABLE_ARGUMENT[_field(names[idx[0]])]) is None:  # looked up at the model's alpha
                self.moving.append((k, comps, idx, np.asarray(_table_of(layout, g).knots)))
                continue
            else:
                j, wgt = _hat_weights(np.asarray(_table_of(layout, g).knots), args[argument])
            for c in comps:
                for jj, ww in zip(j, wgt):
                    fixed.append((np.full(N, k), np.full(N, c), np.arange(N), idx[jj], ww))
        k, c, i, col, wgt = (np.concatenate(a) for a in zip(*fixed)) if fixed else (np.zeros(0, int),) * 5
        pos, keep = self._positions(col, c * N + i, wgt)
        # per stored entry: its index into the probe derivatives (width x 3 x N, then a zero), its
        # weight and its column; entries of the moving and smoothness probes point at the zero
        # padded to a power of two: the compiled pass is shared by patterns of nearby sizes (the ukc
        # of a campaign, the held-out splits)
        size = _bucket(self.keys.size)
        gi = np.full(size, len(seeds[0]) * 3 * N)
        wf, cf = np.zeros(size), np.zeros(size, int)
        gi[pos], wf[pos], cf[pos] = ((k * 3 + c) * N + i)[keep], wgt[keep], col[keep]
        self.fixed = (jnp.asarray(gi), jnp.asarray(wf), jnp.asarray(cf))
        rr = 3 * N + np.repeat(np.arange(len(smooth)), 3)
        pos, keep = self._positions(smooth.ravel(), rr, np.ones(rr.size))
        self.smooth = (pos, np.tile([1.0, -2.0, 1.0], len(smooth))[keep], smooth.ravel()[keep])
        self.seeds = (jnp.asarray(seeds[:, : widths[0]]), jnp.asarray(seeds[:, widths[0] :]))
        self.n_passes = sum(counts)

    def _positions(self, col, row, wgt):
        """Positions in the CSC data of entries (row, col); entries outside the pattern are dropped
        (columns not fitted), which is an error for a nonzero weight in a fitted column."""
        key = col * self.shape[0] + row
        pos = np.minimum(np.searchsorted(self.keys, key), max(self.keys.size - 1, 0))
        found = self.keys[pos] == key if self.keys.size else np.zeros(key.shape, bool)
        if np.any(~found & self.fitted[col] & (wgt != 0)):
            raise RuntimeError("Jacobian entry outside the sparsity pattern (a bug: the pattern is too narrow)")
        return pos[found], found

    def assemble(self, data, g, alpha, dtheta_dz, smooth_factor, smoothness):
        """The sparse Jacobian (in z): ``data`` (at least the stored entries long, writable) holds
        the entries of the data-argument probes (zero elsewhere); the c_P(alpha) entries come from
        the probe derivatives g (passes x 3 x N) at alpha (N), the smoothness rows from the
        transform's derivative."""
        data = data[: self.keys.size]
        if self.moving:
            g, alpha = np.asarray(g), np.asarray(alpha)
        N = self.N
        for k, comps, idx, knots in self.moving:
            j, wgt = _hat_weights(knots, alpha)
            for c in comps:
                for jj, ww in zip(j, wgt):
                    pos, keep = self._positions(idx[jj], c * N + np.arange(N), ww)
                    data[pos] = (g[k, c] * ww * dtheta_dz[idx[jj]])[keep]
        pos, coef, col = self.smooth
        data[pos] = smoothness * smooth_factor * coef * dtheta_dz[col]
        # the index arrays are copied: the matrix is the caller's to change (``_gram`` drops zeros in place)
        return sparse.csc_matrix((data, self.rows.copy(), self.indptr.copy()), shape=self.shape)


def _shifted(c: Coefficients, groups, s) -> Coefficients:
    """``c`` with probe k of ``groups`` moved by s[k]: a table shifted as a whole (its ``shift``),
    a scalar (eta, delta0) added to. At s = 0 the model is that of ``c``."""

    def get(x, g):
        return functools.reduce(getattr, g.split("."), x)

    def nodes(x):
        return [get(x, g).shift if isinstance(get(x, g), Table) else get(x, g) for g in groups]

    def moved(x, k):
        if not isinstance(x, Table):
            return x + s[k]
        return s[k] if x.shift is None else x.shift + s[k]

    new = [moved(get(c, g), k) for k, g in enumerate(groups)]
    return eqx.tree_at(nodes, c, new, is_leaf=lambda x: x is None)


def _before_inflow_cut(group) -> bool:
    """Whether a probe enters the model before its inflow velocities (w_T and the inflow tables,
    eta) or after them (delta0, the torque tables): see _Problem's Jacobian."""
    return not (group.startswith("torque.") or group.endswith(".delta0"))


def _bucket(n: int) -> int:
    """The power of two at or above n (at least 1024): array lengths that share a compilation."""
    return max(1024, 1 << (max(n, 1) - 1).bit_length())


def _hat_weights(knots, x):
    """Knot indices (2 x N) and weights (2 x N) of periodic linear interpolation at angles x [rad]:
    f(x) = w_0 v[j_0] + w_1 v[j_1] (one knot: j = 0, w = 1)."""
    x = np.asarray(x, float)
    m = knots.size
    if m == 1:
        return np.zeros((1, x.size), int), np.ones((1, x.size))
    closed = np.concatenate([knots, [knots[0] + 2 * np.pi]])
    xw = knots[0] + np.mod(x - knots[0], 2 * np.pi)
    j = np.clip(np.searchsorted(closed, xw, side="right") - 1, 0, m - 1)
    t = np.clip((xw - closed[j]) / (closed[j + 1] - closed[j]), 0.0, 1.0)
    return np.stack([j, (j + 1) % m]), np.stack([1.0 - t, t])


_TABLE_ARGUMENT = {"K_m": 4, "zeta": "eps", "uplift": "eps", "w_T": "eps", "c_P_eps": "eps", "F_Q_eps": "eps"}
_TABLE_ARGUMENT.update({"k_Hv": "beta", "F_Q_beta": "beta", "k_Hr": "gamma", "F_Q_gamma": "gamma", "c_P_alpha": None})
_COMPONENT_ROWS = {"w_T": (0, 1, 2), "longitudinal": (0,), "lateral": (1, 2), "torque": (2,)}


def _components(group):
    """The force components (0 F_X, 1 F_Y, 2 F_Q) a parameter group ("lateral.K_m", "w_T", ...) reaches."""
    return _COMPONENT_ROWS["w_T" if group == "w_T" else group.split(".")[0]]


def _table_arguments(pts, ship):
    """The angles the tables are looked up at, per sample of ``pts`` (5 x N), keyed as in
    :data:`_TABLE_ARGUMENT`: delta (row 4 of pts), eps*, beta, gamma (the model's own kinematics)."""
    u, v, r, n, delta = (jnp.asarray(x) for x in np.asarray(pts))
    return {
        4: np.asarray(delta),
        "eps": np.asarray(apparent_loading_angle(u, n, D_P=ship.propeller.D_P)),
        "beta": np.asarray(drift_angle(u, v)),
        "gamma": np.asarray(yaw_angle(u, r, L_pp=ship.L_pp)),
    }


def _sparsity(names, layout, pts, ship, smooth):
    """Which residual rows each parameter can change: a table value only the samples whose argument
    (delta, eps*, beta or gamma: data, not parameters) lies between its neighbouring knots, in the
    components its set feeds (longitudinal: F_X; lateral: F_Y, F_Q; torque: F_Q; w_T: all); c_P(alpha),
    whose argument moves with the parameters, and the scalars every sample of their components."""
    args = _table_arguments(pts, ship)
    N = np.shape(pts)[1]
    S = np.zeros((3 * N + len(smooth), len(names)), bool)
    position = {}
    for i, nm in enumerate(names):
        group = nm.split("@")[0]
        comps = _components(group)
        support = np.ones(N, bool)
        if "@" in nm and _TABLE_ARGUMENT[_field(nm)] is not None:
            knots = np.asarray(_table_of(layout, group).knots)
            j = position[group] = position.get(group, -1) + 1
            m = knots.size
            if m > 2:
                lo, hi = knots[(j - 1) % m], knots[(j + 1) % m]
                width = (hi - lo) % (2 * np.pi)
                # a tolerance above float32 rounding: a wider support only costs storage, never accuracy
                support = (args[_TABLE_ARGUMENT[_field(nm)]] - lo + 1e-5) % (2 * np.pi) <= width + 2e-5
        for c in comps:
            S[c * N : (c + 1) * N, i] = support
    for row, idx in enumerate(smooth):
        S[3 * N + row, idx] = True
    return S


def _directions(names, free, tied):
    """Columns of the parameter directions a stage moves: one per free parameter, with each longitudinal
    parameter moved together with its lateral counterpart when ``tied`` (one shared inflow set)."""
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


def _gram(J: sparse.csc_matrix) -> np.ndarray:
    """J^T J (dense) of a sparse Jacobian, from the sparse product.

    The pattern's entries that are exactly zero at this point (e.g. a table value of the uplift at
    samples outside quadrant 4) are dropped first. Measured on the paper-size campaign (27,151 x 365,
    4 % of the entries in the pattern, 2 % nonzero): 7.6 ms, against 46 ms for the dense product (and
    139 ms to expand the dense Jacobian first), and 8.1 ms with the columns that reach more than a
    tenth of the rows (eta, delta0, ...) multiplied as a dense block; on the small campaign (1561 x
    375) 0.43 ms, against 1.9 ms with that dense block.
    """
    J.eliminate_zeros()  # in place: the LM loop passes a matrix of its own (see _Probes.assemble)
    return (J.T @ J).toarray()


def _columns(J: sparse.csc_matrix, cols) -> sparse.csc_matrix:
    """``J[:, cols]``; without copying the data when ``cols`` is increasing and every column left out
    is empty (a stage that moves every fitted parameter)."""
    if np.all(np.diff(cols) > 0):
        counts = np.diff(J.indptr)
        if counts[cols].sum() == J.nnz:
            return sparse.csc_matrix((J.data, J.indices, np.append(J.indptr[cols], J.nnz)), shape=(J.shape[0], len(cols)))
    return J[:, cols]


def _damped_step(H, g, lam, d):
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


def _levenberg_marquardt(problem, z, P, args, *, max_iter, tol):
    """Minimise |r(z)|^2 over z = z0 + P y (Marquardt scaling, adaptive damping).

    Each iteration takes one sparse Jacobian from the probes' forward passes and forms the normal
    equations from its nonzeros (:func:`_gram`); a rejected step costs one residual evaluation.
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
        return _lm_loop(problem, z, P, P_sparse, args, r, loss, select, cols, t0, max_iter=max_iter, tol=tol)


def _lm_loop(problem, z, P, P_sparse, args, r, loss, select, cols, t0, *, max_iter, tol):
    lam, converged, it = 1e-3, False, 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
        J = problem.jacobian_sparse(jnp.asarray(z), *args)
        J = _columns(J, cols) if select else (J @ P_sparse).tocsc()
        g = J.T @ r
        H = _gram(J)
        d = np.diag(H) + 1e-12 * max(float(np.max(np.diag(H))), 1e-300)
        while True:
            z_new = z + P @ _damped_step(H, g, lam, d)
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
        z, r, loss = z_new, r_new, loss_new
        if problem.trace is not None:
            problem.trace.append((time.perf_counter() - t0, loss))
        lam = max(lam / 3.0, 1e-9)
        if improvement < tol:
            converged = True
            break
    return z, loss, it, converged


def _run_stages(problem, z, base_free, stage_args, stages, *, max_iter, tol):
    log, its, converged = [], 0, True
    for stage, args in zip(stages, stage_args):
        free = base_free & _matches(problem.names, stage.free)
        P = _directions(problem.names, free, stage.tied)
        z, loss, it, conv = _levenberg_marquardt(problem, z, P, args, max_iter=max_iter, tol=tol)
        log.append({"stage": stage.name, "loss": loss, "iterations": it, "free": int(P.shape[1])})
        its += it
        converged = conv
    return z, loss, its, converged, log


def fit_ukc(
    ship: Ship,
    campaign: Campaign,
    *,
    ukc: float = 1.0,
    start=None,
    second_start: bool | object = True,
    knot_step_deg: float = 15.0,
    smoothness: float = 0.01,
    huber: float | None = None,
    heldout: np.ndarray | None = None,
    torque_model: str = "5.3",
    schedule: str = "graduated",
    wake: str = "auto",
    max_iter: int = 60,
    tol: float = 1e-10,
    _problem=None,
    _length=None,
) -> FitResult:
    """Fit all coefficients at one ukc (see the module docstring).

    Args:
        ship: the ship (its propeller, rudder and, for ``start=None``, its coefficients).
        campaign: the campaign; the samples at ``ukc`` are used.
        start: None (the ship's set), "null" (the plain model on the ship's knots) or a coefficient set.
        second_start: repeat the fit from a second start and compare the losses: True (null if the
            first start is not "null", else the ship's set), False, or a start as for ``start``.
        knot_step_deg: the uniform knot spacing added to every table.
        smoothness: weight of the second-difference penalty; huber: Huber threshold (None = least squares).
        heldout: boolean mask over the campaign of held-out samples (not fitted; reported apart).
        torque_model: "2.9", "5.3" or "5.12".
        schedule: a key of :data:`SCHEDULES`: "graduated" (default), "paper" or "joint".
        wake: "auto" (thrust identity when T_P is present), "thrust" (require T_P) or "fit".
    """
    t0 = time.perf_counter()
    sel = np.isclose(campaign.ukc, ukc)
    if not sel.any():
        raise ValueError(f"the campaign has no samples at ukc = {ukc}")
    held = np.zeros(len(campaign), bool) if heldout is None else np.asarray(heldout, bool)
    c_start = start_coefficients(ship, start, ukc=ukc, knot_step_deg=knot_step_deg)
    problem = _problem or _Problem(ship, c_start, torque_model=torque_model, smoothness=smoothness, huber=huber)
    c_start = relayout(problem.layout, c_start)  # one layout for every ukc of a campaign fit
    names = problem.names
    fit_mask, test_mask = sel & ~held, sel & held
    length = _length or int(fit_mask.sum())
    pts, meas, w, sub = _arrays(campaign, fit_mask, length)
    scale = np.asarray([float(np.nanstd(getattr(sub, k))) if np.isfinite(getattr(sub, k)).sum() > 1 else 1.0 for k in FORCES])
    scale = np.where(scale > 0, scale, 1.0)

    # w_T: from the thrust identity, or fitted
    use_thrust = wake == "thrust" or (wake == "auto" and sub.T_P is not None and np.isfinite(sub.T_P).any())
    if wake == "thrust" and (sub.T_P is None or not np.isfinite(sub.T_P).any()):
        raise ValueError("wake='thrust' needs a campaign with measured T_P")
    wake_info = {"source": "fitted"}
    base_free = np.ones(len(names), bool)
    unused_torque = [
        t
        for t in ("torque.c_P_eps", "torque.c_P_alpha", "torque.F_Q_beta", "torque.F_Q_gamma", "torque.F_Q_eps")
        if t not in torque_tables_used(torque_model)
    ]
    base_free &= ~_matches(names, unused_torque)
    wT_table = None
    if use_thrust:
        wT_table, info = wake_from_thrust(ship, sub, c_start.w_T, smoothness=smoothness)
        wi = np.flatnonzero(_matches(names, ("w_T",)))
        base_free[wi[info["identified"]]] = False  # held at the thrust-identity value; the others are fitted
        wake_info = {"source": "thrust identity (4.1)", **info}

    def with_wake(c):
        if wT_table is None:
            return c
        return _set_w_T(c, wT_table)

    # starts
    starts = [("given" if start is None or not isinstance(start, str) else start, c_start)]
    if second_start is True:
        alt = "null" if not (isinstance(start, str) and start == "null") else None
        starts.append(
            (
                "null model" if alt == "null" else "ship coefficients",
                start_coefficients(ship, alt, ukc=ukc, knot_step_deg=knot_step_deg),
            )
        )
    elif second_start is not False and second_start is not None:
        starts.append(("second start", start_coefficients(ship, second_start, ukc=ukc, knot_step_deg=knot_step_deg)))
    if starts[0][0] == "given" and start is None:
        starts[0] = ("ship coefficients", c_start)

    if schedule not in SCHEDULES:
        raise ValueError(f"schedule must be one of {list(SCHEDULES)}, got {schedule!r}")
    stages = SCHEDULES[schedule]
    stage_args = []
    for st in stages:
        m = _stage_mask(st.samples, pts[0], pts[3], float(ship.propeller.D_P)) & (np.arange(length) < len(sub))
        comp = np.asarray([k in st.components for k in FORCES], float)
        stage_args.append(tuple(jnp.asarray(a) for a in (pts, meas, w * m[None, :] * comp[:, None], scale, st.smoothing)))
    full_args = stage_args[-1]
    problem.set_pattern(pts, base_free)

    results = []
    for label, c in starts:
        c = relayout(c_start, with_wake(c))
        theta0, _, _ = parameters(c)
        z0 = problem.inverse(np.asarray(theta0))
        z, loss, its, conv, log = _run_stages(problem, z0, base_free, stage_args, stages, max_iter=max_iter, tol=tol)
        results.append((loss, label, z, its, conv, log))
    best = min(range(len(results)), key=lambda i: results[i][0])
    loss, _, z, its, conv, _ = results[best]
    losses = [r[0] for r in results]
    same = bool(max(losses) - min(losses) <= 1e-3 * max(min(losses), 1e-12))

    # Gauss-Newton standard errors in theta, from the data part of the Jacobian
    free = base_free
    J = np.asarray(problem.jacobian(jnp.asarray(z), *full_args))
    r = np.asarray(problem.residuals(jnp.asarray(z), *full_args))
    rows = 3 * length
    dtheta_dz = np.asarray(jax.vmap(jax.grad(lambda zz, k: _forward(zz, k)))(jnp.asarray(z), jnp.asarray(problem.kind)))
    conv_J = J / np.where(dtheta_dz == 0, 1.0, dtheta_dz)[None, :]
    J_data, J_reg = conv_J[:rows][:, free], conv_J[rows:][:, free]
    n_data = int(np.asarray(full_args[2]).sum())
    dof = max(n_data - int(free.sum()), 1)
    s2 = float(r[:rows] @ r[:rows]) / dof
    # A proper inverse (eigen-decomposition with a floor), not a pseudo-inverse: a direction the data
    # do not fix (e.g. zeta and w_T apart at n = 0, where only zeta (1 - w_T) enters) gets a large
    # standard error instead of none.
    A = J_data.T @ J_data + J_reg.T @ J_reg
    evals, evecs = np.linalg.eigh(A)
    floor = 1e-12 * max(float(evals.max()), 1e-300)
    cov = (evecs / np.maximum(evals, floor)) @ evecs.T * s2
    stderr = np.full(len(names), np.nan)
    stderr[free] = np.sqrt(np.clip(np.diag(cov), 0, None))
    theta = problem.forward(z)
    if use_thrust:
        wi = np.flatnonzero(_matches(names, ("w_T",)))[wake_info["identified"]]
        stderr[wi] = wake_info["stderr"][wake_info["identified"]]
    identifiable = np.isfinite(stderr) & (stderr < 0.05 * np.maximum(np.abs(theta), 0.05))
    no_gradient = np.zeros(len(names), bool)
    no_gradient[free] = np.all(J_data == 0, axis=0)
    reasons = {}
    for i, nm in enumerate(names):
        if identifiable[i]:
            continue
        if _matches([nm], unused_torque)[0]:
            reasons[nm] = f"not used by torque model {torque_model}"
        elif no_gradient[i]:
            reasons[nm] = "no data gradient: no sample of the campaign reaches this value"
        else:
            reasons[nm] = (
                f"standard error {stderr[i]:.3g} is more than 5 % of max(|value|, 0.05) = {max(abs(theta[i]), 0.05):.3g}"
            )
    fitted = problem.rebuild(jnp.asarray(theta))

    # statistics and predictions at every sample of this ukc
    all_pts, _, _, all_sub = _arrays(campaign, sel, int(sel.sum()))
    pred = np.asarray(problem.model(jnp.asarray(z), jnp.asarray(all_pts)))
    held_sel = held[sel]

    def stats(mask):
        if not mask.any():
            return {}
        return {k: regression_stats(pred[i][mask], getattr(all_sub, k)[mask]) for i, k in enumerate(FORCES)}

    return FitResult(
        coefficients=fitted,
        names=names,
        theta=theta,
        stderr=stderr,
        identifiable=identifiable,
        reasons=reasons,
        loss=loss,
        iterations=its,
        converged=conv,
        stages=[{"start": r[1], "loss": r[0], "stages": r[5]} for r in results],
        starts=[{"start": r[1], "loss": r[0]} for r in results],
        same_loss=same,
        stats_fit=stats(~held_sel),
        stats_heldout=stats(held_sel),
        counts=campaign.select(fit_mask).counts(),
        excluded={"held out (whole tests)": int(test_mask.sum())},
        wake=wake_info,
        predicted=pred,
        mask=sel,
        heldout=held_sel,
        seconds=time.perf_counter() - t0,
    )


def _set_w_T(c: Coefficients, table: Table) -> Coefficients:
    return Coefficients(w_T=table, longitudinal=c.longitudinal, lateral=c.lateral, torque=c.torque)


@dataclasses.dataclass
class CampaignFit:
    """Per-ukc fits of a campaign, with pooled statistics (the paper's Tables 2 and 3)."""

    coefficients: CoefficientsByUKC
    per_ukc: dict
    stats_fit: dict
    stats_heldout: dict
    n_samples: int
    torque_model: str
    seconds: float
    schedule: str = "graduated"


def fit_campaign(
    ship: Ship,
    campaign: Campaign,
    *,
    ukc=None,
    heldout_fraction: float = 0.2,
    seed: int = 0,
    progress=None,
    **options,
) -> CampaignFit:
    """Fit one coefficient set per ukc of the campaign (options as :func:`fit_ukc`), held-out split by test_id.

    ``progress``: a callable given a message per ukc (e.g. ``print``).
    """
    t0 = time.perf_counter()
    levels = (
        sorted({float(x) for x in np.unique(campaign.ukc)}, reverse=True)
        if ukc is None
        else [float(x) for x in np.atleast_1d(ukc)]
    )
    held = heldout_mask(campaign, heldout_fraction, seed) if heldout_fraction else np.zeros(len(campaign), bool)
    torque_model = options.get("torque_model", "5.3")
    lengths = [int((np.isclose(campaign.ukc, u) & ~held).sum()) for u in levels]
    length = max(lengths)
    start = options.get("start")
    layout = start_coefficients(ship, start, ukc=levels[0], knot_step_deg=options.get("knot_step_deg", 15.0))
    problem = _Problem(
        ship, layout, torque_model=torque_model, smoothness=options.get("smoothness", 0.01), huber=options.get("huber")
    )
    per = {}
    for u in levels:
        res = fit_ukc(ship, campaign, ukc=u, heldout=held, _problem=problem, _length=length, **options)
        per[u] = res
        if progress is not None:
            progress(
                f"ukc {u:g}: loss {res.loss:.5g} after {res.iterations} iterations, "
                f"held-out R2 "
                + ", ".join(f"{k} {res.stats_heldout.get(k, {}).get('r2', float('nan')):.4f}" for k in FORCES)
                + f" ({res.seconds:.1f} s)"
            )
    # pooled statistics over all ukc
    pred = np.full((3, len(campaign)), np.nan)
    for res in per.values():
        pred[:, res.mask] = res.predicted
    in_fit = np.zeros(len(campaign), bool)
    for u in levels:
        in_fit |= np.isclose(campaign.ukc, u)

    def pooled(mask):
        if not mask.any():
            return {}
        return {k: regression_stats(pred[i][mask], getattr(campaign, k)[mask]) for i, k in enumerate(FORCES)}

    coeffs = CoefficientsByUKC(ukc=tuple(levels), sets=tuple(per[u].coefficients for u in levels))
    return CampaignFit(
        coefficients=coeffs,
        per_ukc=per,
        stats_fit=pooled(in_fit & ~held),
        stats_heldout=pooled(in_fit & held),
        n_samples=int(in_fit.sum()),
        torque_model=torque_model,
        seconds=time.perf_counter() - t0,
        schedule=options.get("schedule", "graduated"),
    )
