"""The term search: force terms the effect library lacks, built from the model's own parts and chosen by
sparse regression on a fitted model's residuals with cross-validation by test.

A candidate term is a *part* of the model times a *multiplier*, so every candidate is a force (or, on
F_Q, a moment) by construction:

- parts, per sample, as ship-axis vectors (F_X, F_Y, F_Q) from the lateral set's inflow (the set F_Y and
  the torque are computed with), with q = 1/2 rho A_R V_R^2: the ``lift`` q C_L and the ``drag`` q C_D, each
  along its own direction (forces.py); the dynamic pressure along the chord (``q_chord``, (cos delta,
  sin delta)) and normal to it (``q_normal``, (-sin delta, cos delta)); the slipstream's pressure
  1/2 rho A_R q_jet along the chord (``jet_chord``, the longitudinal set's q_jet as in the jet swirl); and
  a moment q c on the stock (``q_torque``, F_Q only);
- multipliers: 1, sin(k theta), cos(k theta) (k = 1, 2) and sign(theta) for theta one of alpha (the lateral
  set's inflow angle), delta, eps*, beta, gamma.

:func:`search_terms` fits, for one measured component, the amplitude of each candidate to the residual
of the given coefficients (measured minus modelled, in the frame it was measured in) on the training
folds, and scores it by the held-out error over the folds (:func:`rudderjax.calibration.fold_ids`: whole
tests); then adds terms greedily (sequential least squares, the amplitudes refitted together) while each
lowers the cross-validated error by ``min_gain`` (relative) consistently over the tests (the signed-rank
score :func:`rudderjax.calibration.crossval.paired_z` >= ``min_z``). Bootstrap resamples of the tests give
each chosen term's selection frequency (its stability). The amplitudes are linear on top of the given
fit: a screen of the residuals, not a refit of the model with the term in it.
"""

from __future__ import annotations

import dataclasses
import itertools

import jax.numpy as jnp
import numpy as np

from ..calibration.crossval import CVSummary, fold_ids, paired_z
from ..campaign import Campaign
from ..forces import rudder_force
from ..kinematics import drift_angle, yaw_angle
from ..model import evaluate, model_inflow, select_coefficients
from ..openwater import with_suction_loss

__all__ = ["PARTS", "ANGLES", "MULTIPLIERS", "Term", "TermSearch", "candidate_terms", "term_columns", "search_terms"]

PARTS = ("lift", "drag", "q_chord", "q_normal", "jet_chord", "q_torque")
ANGLES = ("alpha", "delta", "eps_star", "beta", "gamma")
MULTIPLIERS = ("sin", "cos", "sin2", "cos2", "sign")
_ROWS = {"F_X": 0, "F_T": 0, "F_Y": 1, "F_N": 1, "F_Q": 2}
_SYMBOL = {"alpha": "alpha", "delta": "delta", "eps_star": "eps*", "beta": "beta", "gamma": "gamma"}


@dataclasses.dataclass(frozen=True)
class Term:
    """One candidate: ``part`` times a multiplier (``kind`` of ``angle``; both None: the constant 1)."""

    part: str
    angle: str | None = None
    kind: str | None = None

    @property
    def formula(self) -> str:
        if self.angle is None:
            return self.part
        a = _SYMBOL[self.angle]
        f = {"sin": f"sin {a}", "cos": f"cos {a}", "sin2": f"sin 2{a}", "cos2": f"cos 2{a}", "sign": f"sign {a}"}
        return f"{self.part} x {f[self.kind]}"

    def multiplier(self, angles: dict) -> np.ndarray:
        if self.angle is None:
            return 1.0
        x = angles[self.angle]
        return {
            "sin": np.sin(x),
            "cos": np.cos(x),
            "sin2": np.sin(2 * x),
            "cos2": np.cos(2 * x),
            "sign": np.sign(x),
        }[self.kind]


def candidate_terms(parts=PARTS, angles=ANGLES, multipliers=MULTIPLIERS) -> list:
    """Every part alone and times every multiplier of every angle (6 x 26 = 156 by default)."""
    out = [Term(p) for p in parts]
    out += [Term(p, a, k) for p, a, k in itertools.product(parts, angles, multipliers)]
    return out


def _parts(ship, c, campaign: Campaign, torque_model):
    """The parts (name -> 3 x N ship-axis array), the angles (name -> N) and the model (3 x N) at every sample."""
    u, v, r, n = (np.asarray(getattr(campaign, k), float) for k in ("u", "v", "r", "n"))
    delta = np.deg2rad(np.asarray(campaign.delta, float))
    f = evaluate(ship, c, u, v, r, n, delta, torque_model=torque_model)
    flow = f.flow_y
    ow = ship.rudder.open_water
    C_L, C_D = with_suction_loss(ow.C_L(flow.alpha), ow.C_D(flow.alpha), flow.alpha, c.suction_loss)
    rho, A_R = ship.rho, ship.rudder.A_R
    lift = rudder_force(flow, C_L=C_L, C_D=0.0, rho=rho, A_R=A_R)
    drag = rudder_force(flow, C_L=0.0, C_D=C_D, rho=rho, A_R=A_R)
    q = 0.5 * rho * A_R * np.asarray(flow.V_R) ** 2
    q_jet = 0.5 * rho * A_R * np.asarray(model_inflow(ship, c, u, v, r, n, delta)[1][2])
    zero = np.zeros_like(q)
    cd, sd = np.cos(delta), np.sin(delta)
    parts = {
        "lift": np.stack([np.asarray(lift[0]), np.asarray(lift[1]), zero]),
        "drag": np.stack([np.asarray(drag[0]), np.asarray(drag[1]), zero]),
        "q_chord": np.stack([q * cd, q * sd, zero]),
        "q_normal": np.stack([-q * sd, q * cd, zero]),
        "jet_chord": np.stack([q_jet * cd, q_jet * sd, zero]),
        "q_torque": np.stack([zero, zero, q * ship.rudder.chord]),
    }
    angles = {
        "alpha": np.asarray(flow.alpha),
        "delta": delta,
        "eps_star": np.asarray(f.eps_star),
        "beta": np.asarray(drift_angle(jnp.asarray(u), jnp.asarray(v))),
        "gamma": np.asarray(yaw_angle(jnp.asarray(u), jnp.asarray(r), L_pp=ship.L_pp)),
    }
    return parts, angles, np.stack([np.asarray(f.F_X), np.asarray(f.F_Y), np.asarray(f.F_Q)])


def _measured_frame(F, angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * F[0] + s * F[1], c * F[1] - s * F[0], F[2]])


def term_columns(ship, coefficients, campaign: Campaign, terms, *, torque_model: str = "5.3") -> tuple:
    """(columns, model): each term's value (len(terms) x 3 x N) and the model's (3 x N, with
    ``torque_model``), in each sample's measured frame (F_T, F_N where it was measured in rudder axes).
    ``coefficients``: one set, or a per-ukc collection (the set of the campaign's first ukc)."""
    ukc = float(np.asarray(campaign.ukc)[0]) if hasattr(coefficients, "sets") else None
    c = select_coefficients(coefficients, ukc)
    parts, angles, model = _parts(ship, c, campaign, torque_model)
    turn = campaign.frame_angle()
    cols = np.stack([_measured_frame(parts[t.part] * t.multiplier(angles), turn) for t in terms])
    return cols, _measured_frame(model, turn)


@dataclasses.dataclass(frozen=True)
class TermSearch:
    """The result of :func:`search_terms` for one component.

    Attributes:
        component: the measured component searched ("F_X", "F_T", ...).
        terms: the chosen terms, in order of addition (empty: none passes); amplitudes: their values [-].
        cv_before, cv_after: the cross-validated error (held-out SS over the SS about the mean) of the
            residual without and with the chosen terms.
        frequency: per chosen term, the share of bootstrap resamples of the tests whose search chooses it
            (or a term ambiguous with it).
        ambiguous: per chosen term, the other candidates the samples cannot tell from it (columns with a
            correlation of at least 0.99 over the samples: at beta = 0 everywhere, ``lift x cos beta`` is
            ``lift``).
        ranking: the best single terms, (formula, cross-validated error), best first.
        candidates: how many terms were searched.
    """

    component: str
    terms: tuple
    amplitudes: tuple
    cv_before: float
    cv_after: float
    frequency: tuple
    ambiguous: tuple
    ranking: tuple
    candidates: int

    @property
    def formula(self) -> str:
        """The chosen terms as one formula, ``+0.42 drag x sign delta + ...`` (empty: none)."""
        return " ".join(f"{a:+.3g} {t.formula}" for t, a in zip(self.terms, self.amplitudes))


def _cv(X, y, test_index, fold):
    """Held-out squared residuals of y on the columns X (N x k, least squares on the other folds), and
    their sum per test."""
    sq = np.zeros_like(y)
    for k in np.unique(fold):
        tr, te = fold != k, fold == k
        a = np.linalg.lstsq(X[tr], y[tr], rcond=None)[0] if X.shape[1] else np.zeros(0)
        sq[te] = (y[te] - X[te] @ a) ** 2
    return sq, np.bincount(test_index, sq, test_index.max() + 1)


def _summary(sq, per_test, sst) -> CVSummary:
    return CVSummary(error=float(sq.sum() / sst), r2={}, per_test=per_test / sst, floor=0.0)


def _forward(cols, y, test_index, fold, sst, max_terms, min_gain, min_z):
    """Greedy forward selection on the columns (candidates x N): the chosen indices and their summaries."""
    chosen = []
    current = _summary(*_cv(np.zeros((y.size, 0)), y, test_index, fold), sst)
    first_errors = None
    while len(chosen) < max_terms:
        trials = {}
        for j in range(cols.shape[0]):
            if j in chosen or not np.any(cols[j]):
                continue
            X = cols[[*chosen, j]].T
            trials[j] = _summary(*_cv(X, y, test_index, fold), sst)
        if first_errors is None:
            first_errors = {j: s.error for j, s in trials.items()}
        if not trials:
            break
        j = min(trials, key=lambda i: trials[i].error)
        best = trials[j]
        if best.error > (1 - min_gain) * current.error or paired_z(current, best) < min_z:
            break
        chosen.append(j)
        current = best
    return chosen, current, first_errors or {}


def search_terms(
    ship,
    coefficients,
    campaign: Campaign,
    component: str,
    *,
    torque_model: str = "5.3",
    terms=None,
    mask=None,
    max_terms: int = 2,
    folds: int = 5,
    seed: int = 0,
    min_gain: float = 0.05,
    min_z: float = 1.0,
    bootstrap: int = 30,
    top: int = 10,
) -> TermSearch:
    """Search the candidate ``terms`` (default :func:`candidate_terms`) for what the ``coefficients``
    leave in ``component`` ("F_X", "F_Y", "F_Q", "F_T" or "F_N") of the campaign's samples ``mask``
    (default all measured ones), the model evaluated with ``torque_model`` (the fit's); the module
    docstring says how. One ukc at a time (``mask``)."""
    if component not in _ROWS:
        raise ValueError(f"component must be one of {list(_ROWS)}, got {component!r}")
    terms = candidate_terms() if terms is None else list(terms)
    meas = np.asarray(getattr(campaign, component), float)
    ok = np.isfinite(meas) & (np.ones(len(campaign), bool) if mask is None else np.asarray(mask, bool))
    if component in ("F_X", "F_Y"):
        ok &= campaign.frame == "ship"
    elif component in ("F_T", "F_N"):
        ok &= campaign.frame == "rudder"
    if ok.sum() < 2 * folds:
        raise ValueError(f"{component}: {int(ok.sum())} measured samples, too few for {folds}-fold cross-validation")
    sub = campaign.select(ok)
    if np.unique(sub.ukc).size > 1:
        raise ValueError(f"{component}: the samples hold {np.unique(sub.ukc).size} ukc; search one at a time (mask)")
    cols, model = term_columns(ship, coefficients, sub, terms, torque_model=torque_model)
    row = _ROWS[component]
    y = meas[ok] - model[row]
    X = cols[:, row, :]
    sst = float(np.sum((meas[ok] - meas[ok].mean()) ** 2))
    test_index = np.unique(sub.test_id, return_inverse=True)[1].ravel()
    fold = fold_ids(sub, folds, seed)
    chosen, final, first = _forward(X, y, test_index, fold, sst, max_terms, min_gain, min_z)
    base = _summary(*_cv(np.zeros((y.size, 0)), y, test_index, fold), sst)
    amplitudes = np.linalg.lstsq(X[chosen].T, y, rcond=None)[0] if chosen else np.zeros(0)
    same = [_collinear(X, j) for j in chosen]
    frequency = _frequency(X, y, test_index, same, folds, seed, sst, min_gain, min_z, bootstrap)
    ranking = tuple((terms[j].formula, e) for j, e in sorted(first.items(), key=lambda t: t[1])[:top])
    return TermSearch(
        component=component,
        terms=tuple(terms[j] for j in chosen),
        amplitudes=tuple(float(a) for a in amplitudes),
        cv_before=base.error,
        cv_after=final.error if chosen else base.error,
        frequency=frequency,
        ambiguous=tuple(tuple(terms[i].formula for i in idx if i != j) for j, idx in zip(chosen, same)),
        ranking=ranking,
        candidates=len(terms),
    )


def _collinear(X, j, threshold=0.99):
    """The candidates whose column correlates with column ``j`` by at least ``threshold`` (``j`` included)."""
    norms = np.linalg.norm(X, axis=1)
    ok = norms > 0
    rho = np.zeros(X.shape[0])
    rho[ok] = np.abs(X[ok] @ X[j]) / (norms[ok] * norms[j])
    return tuple(int(i) for i in np.flatnonzero(rho >= threshold))


def _frequency(X, y, test_index, same, folds, seed, sst, min_gain, min_z, bootstrap):
    """Per chosen term (``same``: its ambiguous group), the share of ``bootstrap`` resamples of the tests
    (with replacement) whose search chooses a term of its group."""
    if not same or bootstrap <= 0:
        return tuple(0.0 for _ in same)
    rng = np.random.default_rng(seed)
    tests = test_index.max() + 1
    firsts = []
    for _ in range(bootstrap):
        draw = rng.integers(0, tests, tests)
        idx = np.concatenate([np.flatnonzero(test_index == t) for t in draw])
        new_test = np.concatenate([np.full((test_index == t).sum(), i) for i, t in enumerate(draw)])
        fold = new_test % folds
        picked, _, _ = _forward(X[:, idx], y[idx], new_test, fold, sst * idx.size / y.size, len(same), min_gain, min_z)
        firsts.append(picked)
    return tuple(float(np.mean([np.isin(p, group).any() for p in firsts])) for group in same)
