"""The Fisher information of each candidate test, from the model's Jacobian at a prior coefficient set.

For a test t with samples i and force components c (F_X, F_Y, F_Q), independent Gaussian noise of
standard deviation sigma_c [N, N, N m] gives the information block

    F_t = sum_i sum_c  (d F_c(x_i) / d theta)^T (d F_c(x_i) / d theta) / sigma_c^2,

theta the values of the calibration's full-table model (every table value at its knots, 15 deg apart
by default, the longitudinal and lateral sets apart, eta and delta0; the torque tables the torque
model reads). Held out of theta: w_T, which the measured thrust fixes (:func:`rudderjax.calibration.
wake_from_thrust`) and which is held at the prior, and the jet swirl (beyond the paper; the growth adds
it where the data ask for it). The Jacobian is the calibration's own sparse probe Jacobian
(:class:`rudderjax.calibration.Problem`), so a test touches only the knots its samples reach: each
block is kept as its support (the parameter indices it reaches) and a factor R_t with
F_t = R_t^T R_t on that support (from a QR of the test's whitened rows).

The calibration's smoothness penalty is the prior information: the fit minimises
sum ((F - m) / sd_c)^2 + sum (s D theta)^2 (s the smoothness, D the second differences of every
periodic table), so in units of the noise its penalty adds A_s^T A_s / s_n^2, where s_n is the rms over
the components of sigma_c / sd_c (the noise in the fit's normalised units, sd_c the standard deviation of
the component over the paper programme at the prior). A ridge of 1e-9 x the mean diagonal of the paper
programme's information keeps every design's information invertible; a value no test reaches then has a
huge variance and is "not identifiable".

The noise defaults to 2 % of each component's rms over the paper programme at the prior, in newtons,
the same for every design: a design is compared with another at the same noise (the campaign
generator's ``noise`` is relative to the campaign's own rms, so it differs between designs; use
``noise_newtons`` there).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..coefficients import Coefficients, CoefficientsByUKC
from ..model import evaluate, select_coefficients
from ..parameters import BEYOND_PAPER, parameters, refine_tables
from ..programme import CaptiveTest, programme
from ..ship import Ship
from ..synthetic import captive_programme
from ..tables import Table

__all__ = [
    "CampaignRun",
    "campaign_runs",
    "Information",
    "candidate_information",
    "default_noise",
    "prior_draws",
    "RIDGE",
    "NOISE_FRACTION",
]

RIDGE = 1e-9
NOISE_FRACTION = 0.02
_TORQUE = ("torque.c_P_eps", "torque.c_P_alpha", "torque.F_Q_beta", "torque.F_Q_gamma", "torque.F_Q_eps")


@dataclasses.dataclass
class Information:
    """The candidate tests' information blocks at one prior set (one ukc).

    Attributes:
        tests: the candidates (:class:`rudderjax.programme.CaptiveTest`); samples: samples per test.
        names: display names of the designed parameters (theta); theta: their prior values.
        support: per test, the indices into theta its samples reach; factor: per test, R_t (k x |support|)
            with F_t = R_t^T R_t there.
        prior: the smoothness prior's information (p x p) plus the ridge; noise: sigma of F_X, F_Y [N],
            F_Q [N m]; smoothness: the calibration's smoothness weight it was built with.
        coefficients: the prior set on the fit's knot layout; index: its :class:`ParameterIndex`;
            free: per parameter of that index, whether it is in theta.
        data_diagonal: the diagonal of every candidate's information together (no prior).
    """

    tests: list
    samples: np.ndarray
    names: list
    theta: np.ndarray
    support: list
    factor: list
    prior: np.ndarray
    noise: np.ndarray
    smoothness: float
    coefficients: Coefficients
    index: object
    free: np.ndarray
    data_diagonal: np.ndarray

    @property
    def p(self) -> int:
        return self.theta.size

    def block(self, t: int) -> np.ndarray:
        """F_t as a dense p x p matrix."""
        out = np.zeros((self.p, self.p))
        s = self.support[t]
        out[np.ix_(s, s)] = self.factor[t].T @ self.factor[t]
        return out

    def total(self, counts) -> np.ndarray:
        """The information of a design: the prior plus counts[t] x F_t (counts per candidate; repeats > 1)."""
        F = self.prior.copy()
        for t in np.flatnonzero(np.asarray(counts)):
            s = self.support[t]
            F[np.ix_(s, s)] += counts[t] * (self.factor[t].T @ self.factor[t])
        return F


def _prior_set(ship: Ship, prior, ukc: float, knot_step_deg: float) -> Coefficients:
    c = ship.coefficients if prior is None else prior
    c = select_coefficients(c, ukc if isinstance(c, CoefficientsByUKC) else None)
    return refine_tables(c, knot_step_deg)


@dataclasses.dataclass(frozen=True)
class CampaignRun:
    """A test of a measured campaign as a candidate: its id and type (its samples are the campaign's)."""

    test_id: str
    test_type: str


def campaign_runs(campaign) -> list:
    """The tests of a campaign as candidates (:class:`CampaignRun`, in the order of their first sample)."""
    ids, first = np.unique(campaign.test_id, return_index=True)
    order = np.argsort(first)
    return [CampaignRun(str(ids[k]), str(campaign.test_type[first[k]])) for k in order]


def _points(ship: Ship, tests, campaign=None) -> tuple:
    """(pts 5 x N with delta in rad, the test of every sample, samples per test)."""
    if campaign is not None:  # the campaign's own samples, test by test
        parts = [np.flatnonzero(campaign.test_id == t.test_id) for t in tests]
        idx = np.concatenate(parts)
        pts = np.stack([campaign.u[idx], campaign.v[idx], campaign.r[idx], campaign.n[idx], np.deg2rad(campaign.delta[idx])])
        owner = np.concatenate([np.full(p.size, j) for j, p in enumerate(parts)])
        return pts, owner, np.asarray([p.size for p in parts])
    matrix = captive_programme(ship, tests=tests)
    keys = ("u", "v", "r", "n", "delta")
    flat = {k: np.concatenate([m[k] for m in matrix]) for k in keys}
    flat["delta"] = np.deg2rad(flat["delta"])
    owner = np.concatenate([np.full(m["t"].size, j) for j, m in enumerate(matrix)])
    return np.stack([flat[k] for k in keys]), owner, np.asarray([m["t"].size for m in matrix])


@eqx.filter_jit
def _model(ship, c, pts, torque_model):
    from ..kinematics import apparent_loading_angle
    from ..propeller import thrust

    u, v, r, n, delta = pts
    f = evaluate(ship, c, u, v, r, n, delta, torque_model=torque_model)
    w_T = c.w_T(apparent_loading_angle(u, n, D_P=ship.propeller.D_P))
    T = thrust(ship.propeller.C_T, u, n, rho=ship.rho, D_P=ship.propeller.D_P, w_T=w_T)
    return jnp.stack([f.F_X, f.F_Y, f.F_Q, T])


def _forces(ship, c, pts, torque_model) -> np.ndarray:
    """F_X, F_Y, F_Q and T_P (4 x N) at the points (one compiled program)."""
    return np.asarray(_model(ship, c, jnp.asarray(pts), torque_model))


def default_noise(ship: Ship, prior=None, *, ukc: float = 1.0, torque_model: str = "5.3", fraction: float = NOISE_FRACTION):
    """The default noise: ``fraction`` of each component's rms over the paper programme at the prior, as
    sigma of F_X, F_Y [N], F_Q [N m] and T_P [N] (the last for simulating a plan, :func:`rudderjax.
    synthetic.generate_campaign`'s ``noise_newtons``)."""
    c = select_coefficients(
        ship.coefficients if prior is None else prior,
        ukc
        if isinstance(prior, CoefficientsByUKC) or prior is None and isinstance(ship.coefficients, CoefficientsByUKC)
        else None,
    )
    pts, _, _ = _points(ship, programme("paper"))
    return fraction * np.sqrt(np.mean(_forces(ship, c, pts, torque_model) ** 2, axis=1))


def candidate_information(
    ship: Ship,
    tests=None,
    *,
    prior=None,
    ukc: float = 1.0,
    noise=None,
    torque_model: str = "5.3",
    knot_step_deg: float = 15.0,
    smoothness: float = 0.01,
) -> Information:
    """The information blocks of ``tests`` (default: the paper programme) at the prior set (module docstring).

    Args:
        ship: the ship; tests: a list of :class:`rudderjax.programme.CaptiveTest`, a programme name, or a
            measured :class:`rudderjax.Campaign` (its tests at ``ukc`` as candidates, :class:`CampaignRun`,
            with the samples it has: which of its runs would have been worth running).
        prior: a coefficient set or per-ukc collection (default: the ship's set); ukc: which of its sets.
        noise: sigma of F_X, F_Y [N] and F_Q [N m] (three numbers; default :func:`default_noise`).
        torque_model, knot_step_deg, smoothness: as the calibration's (:func:`rudderjax.fit_ukc`).
    """
    from ..calibration.problem import Problem
    from ..calibration.schedule import torque_tables_used

    tests, campaign = _candidates(tests, ukc)
    if noise is not None:
        noise = np.asarray(noise, float)
        if noise.shape != (3,) or not np.all(np.isfinite(noise) & (noise > 0)):
            raise ValueError(f"noise must be three finite numbers > 0 (F_X, F_Y [N], F_Q [N m]), got {noise!r}")
    layout = _prior_set(ship, prior, ukc, knot_step_deg)
    # the paper programme's forces at the prior, once: the default noise and the fit's residual scales
    ref_F = _forces(ship, layout, _points(ship, programme("paper"))[0], torque_model)[:3]
    noise = NOISE_FRACTION * np.sqrt(np.mean(ref_F**2, axis=1)) if noise is None else noise
    problem = Problem(ship, layout, torque_model=torque_model, smoothness=smoothness)
    index = problem.index
    unused = index.matches([t for t in _TORQUE if t not in torque_tables_used(torque_model)])
    free = ~unused & ~index.matches([*BEYOND_PAPER, "w_T"])
    theta_all = np.asarray(parameters(layout)[0])
    z = problem.inverse(theta_all)

    pts, owner, samples = _points(ship, tests, campaign)
    N = pts.shape[1]
    sd = np.std(ref_F, axis=1)
    s_n = float(np.sqrt(np.mean((noise / np.where(sd > 0, sd, 1.0)) ** 2)))

    problem.set_pattern(pts, free)
    args = (jnp.asarray(pts), jnp.zeros((3, N)), jnp.ones((3, N)), jnp.asarray(noise), 1.0)
    J = problem.jacobian_sparse(jnp.asarray(z), *args).tocsr()
    dtheta = problem.dtheta_dz(z)
    cols = np.flatnonzero(free)
    to_theta = 1.0 / np.where(dtheta[cols] == 0, 1.0, dtheta[cols])
    J_data = (J[: 3 * N][:, cols] @ _diag(to_theta)).tocsr()
    J_smooth = (J[3 * N :][:, cols] @ _diag(to_theta)).toarray()

    support, factor = _blocks(J_data, owner, len(tests))
    prior_info = J_smooth.T @ J_smooth / s_n**2
    data_diag = np.asarray(J_data.multiply(J_data).sum(axis=0)).ravel()
    if tests == programme("paper"):
        ref_diag = data_diag
    else:  # the ridge is set by the paper programme's information, whatever the candidates
        options = dict(torque_model=torque_model, knot_step_deg=knot_step_deg, smoothness=smoothness)
        ref_diag = candidate_information(ship, "paper", prior=prior, ukc=ukc, noise=noise, **options).data_diagonal
    return Information(
        tests=tests,
        samples=samples,
        names=[index.names[i] for i in cols],
        theta=theta_all[cols],
        support=support,
        factor=factor,
        prior=prior_info + RIDGE * float(np.mean(ref_diag)) * np.eye(cols.size),
        noise=noise,
        smoothness=float(smoothness),
        coefficients=layout,
        index=index,
        free=free,
        data_diagonal=data_diag,
    )


def _candidates(tests, ukc):
    """(the candidate tests, the campaign at ``ukc`` where ``tests`` is a measured campaign, else None)."""
    from ..campaign import Campaign

    campaign = None
    if isinstance(tests, Campaign):  # a measured campaign: its tests at ukc are the candidates
        campaign = tests.select(np.isclose(tests.ukc, ukc))
        if not len(campaign):
            raise ValueError(f"the campaign has no samples at ukc = {ukc}")
        tests = campaign_runs(campaign)
    else:
        tests = programme("paper" if tests is None else tests) if tests is None or isinstance(tests, str) else list(tests)
        if not all(isinstance(t, CaptiveTest) for t in tests):
            raise TypeError("tests must be rudderjax.programme.CaptiveTest instances, a programme name or a Campaign")
    if not tests:
        raise ValueError("no candidate tests")
    return tests, campaign


def _blocks(J_data, owner, n_tests):
    """Per test, the parameters its rows reach (support) and the R factor of its rows there (its
    information is R^T R)."""
    order = np.argsort(np.tile(owner, 3), kind="stable")
    rows_of = np.split(order, np.cumsum(np.bincount(np.tile(owner, 3), minlength=n_tests))[:-1])
    support, factor = [], []
    for rows in rows_of:
        block = J_data[rows].tocsc()
        s = np.flatnonzero(np.diff(block.indptr) > 0)
        M = block[:, s].toarray()
        if M.shape[0] > M.shape[1]:
            M = np.linalg.qr(M, mode="r")
        support.append(s)
        factor.append(M)
    return support, factor


def _diag(x):
    from scipy import sparse

    return sparse.diags(x)


def prior_draws(prior: Coefficients, draws: int, *, scale: float = 0.1, seed: int = 0) -> list:
    """``draws`` coefficient sets around ``prior``: every table's values times 1 + a smooth random
    periodic function of rms ``scale`` (three Fourier modes, the same draw for the longitudinal and
    lateral sets' table of one name), eta and delta0 unchanged; K_m and eta kept in (0, 1), the positive
    tables positive. The robust design averages its criterion over these."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(int(draws)):
        modes: dict = {}

        def perturb(path_name, t, modes=modes):
            key = path_name.split(".")[-1]
            if key not in modes:
                a = rng.standard_normal((3, 2)) * scale / np.sqrt(3.0)
                modes[key] = a
            a = modes[key]
            k = np.asarray(t.knots)
            f = sum(a[m, 0] * np.cos((m + 1) * k) + a[m, 1] * np.sin((m + 1) * k) for m in range(3))
            v = np.asarray(t.values) * (1.0 + f)
            if key == "K_m":
                v = np.clip(v, 1e-3, 1 - 1e-3)
            return Table(knots=k, values=v)

        c = prior
        for direction in ("longitudinal", "lateral"):
            for name in ("K_m", "zeta", "k_Hv", "k_Hr", "uplift"):
                c = eqx.tree_at(
                    lambda x, d=direction, n=name: getattr(getattr(x, d), n),
                    c,
                    perturb(name, getattr(getattr(c, direction), name)),
                )
        for name in ("c_P_eps", "c_P_alpha", "F_Q_beta", "F_Q_gamma", "F_Q_eps"):
            c = eqx.tree_at(lambda x, n=name: getattr(x.torque, n), c, perturb(name, getattr(c.torque, name)))
        out.append(c)
    return out
