"""The term search: force terms the effect library lacks, built from the model's own parts and chosen by
sparse regression on a fitted model's residuals with cross-validation by test.

The candidates are the written terms of :mod:`rudderjax.written_terms` on the component searched: a part
of the model (the lift, the drag, the dynamic pressure along and normal to the chord, the slipstream's
pressure, a moment q c) times a multiplier (1, sin k theta, cos k theta, sign theta of theta = alpha,
delta, eps*, beta, gamma), each a force (a moment on F_Q) by construction; 156 by default.

:func:`search_terms` fits, for one measured component, the amplitude of each candidate to the residual
of the given coefficients (measured minus modelled, in the frame it was measured in) on the training
folds, and scores it by the held-out error over the folds (:func:`rudderjax.calibration.fold_ids`: whole
tests); then adds terms greedily (sequential least squares, the amplitudes refitted together) while each
lowers the cross-validated error by ``min_gain`` (relative) consistently over the tests (the signed-rank
score :func:`rudderjax.calibration.crossval.paired_z` >= ``min_z``). Bootstrap resamples of the tests give
each chosen term's selection frequency (its stability), and the candidates whose columns the samples
cannot tell from a chosen one are named with it. The amplitudes are linear on top of the given fit: a
screen of the residuals; :func:`rudderjax.written_terms.with_terms` puts the chosen terms into a set.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..calibration.crossval import CVSummary, fold_ids, paired_z
from ..campaign import Campaign, to_rudder_frame
from ..model import model_forces, model_inflow, select_coefficients
from ..openwater import with_suction_loss
from ..written_terms import Term, candidate_terms, term_angles, term_parts

__all__ = ["Term", "TermSearch", "candidate_terms", "term_columns", "search_terms"]

_ROWS = {"F_X": 0, "F_T": 0, "F_Y": 1, "F_N": 1, "F_Q": 2}


def _parts(ship, c, campaign: Campaign, torque_model):
    """The parts and the angles at every sample (:func:`rudderjax.written_terms.term_parts`), and the
    model's (F_X, F_Y, F_Q) (3 x N, ship axes)."""
    u, v, r, n = (jnp.asarray(getattr(campaign, k), float) for k in ("u", "v", "r", "n"))
    delta = jnp.deg2rad(jnp.asarray(campaign.delta, float))
    p, velocities = model_inflow(ship, c, u, v, r, n, delta)  # the model cut in two: one inflow pass
    f = model_forces(ship, c, p, velocities, torque_model)
    flow = f.flow_y
    ow = ship.rudder.open_water
    C_L, C_D = with_suction_loss(ow.C_L(flow.alpha), ow.C_D(flow.alpha), flow.alpha, c.suction_loss)
    rho, A_R = ship.rho, ship.rudder.A_R
    parts = term_parts(flow, C_L, C_D, velocities[2], delta=p.delta, rho=rho, A_R=A_R, chord=ship.rudder.chord)
    return parts, term_angles(flow.alpha, p), np.stack([np.asarray(f.F_X), np.asarray(f.F_Y), np.asarray(f.F_Q)])


def _measured_frame(F, campaign: Campaign):
    """Model rows (3 x N, ship axes) in each sample's measured frame (:func:`rudderjax.campaign.to_rudder_frame`)."""
    T, N = to_rudder_frame(campaign.delta, F[0], F[1])
    rudder = campaign.frame == "rudder"
    return np.stack([np.where(rudder, T, F[0]), np.where(rudder, N, F[1]), F[2]])


def term_columns(ship, coefficients, campaign: Campaign, terms, *, torque_model: str = "5.3") -> tuple:
    """(columns, model): each term's value at amplitude 1 in its own component (len(terms) x N), and the
    model's rows (3 x N, with ``torque_model``) in each sample's measured frame (F_T, F_N where it was
    measured in rudder axes). ``coefficients``: one set, or a per-ukc collection (the set of the
    campaign's first ukc)."""
    ukc = float(np.asarray(campaign.ukc)[0]) if hasattr(coefficients, "sets") else None
    c = select_coefficients(coefficients, ukc)
    parts, angles, model = _parts(ship, c, campaign, torque_model)
    cols = np.stack([np.asarray(t.value(parts, angles) * jnp.ones_like(angles["delta"])) for t in terms])
    return cols, _measured_frame(model, campaign)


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
    """Greedy forward selection on the columns (candidates x N): the chosen indices, the summaries without
    and with them, and each candidate's error alone."""
    chosen = []
    current = base = _summary(*_cv(np.zeros((y.size, 0)), y, test_index, fold), sst)
    first_errors = None
    live = _nonzero(cols)
    while len(chosen) < max_terms:
        trials = {}
        for j in np.flatnonzero(live):
            if j in chosen:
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
    return chosen, base, current, first_errors or {}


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
    terms = candidate_terms(component) if terms is None else [t.on(component) for t in terms]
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
    y = meas[ok] - model[_ROWS[component]]
    X = cols
    sst = float(np.sum((meas[ok] - meas[ok].mean()) ** 2))
    test_index = np.unique(sub.test_id, return_inverse=True)[1].ravel()
    fold = fold_ids(sub, folds, seed)
    chosen, base, final, first = _forward(X, y, test_index, fold, sst, max_terms, min_gain, min_z)
    amplitudes = np.linalg.lstsq(X[chosen].T, y, rcond=None)[0] if chosen else np.zeros(0)
    same = [_collinear(X, j) for j in chosen]
    frequency = _frequency(X, y, test_index, same, folds, seed, sst, min_gain, min_z, bootstrap)
    ranking = tuple((terms[j].formula, e) for j, e in sorted(first.items(), key=lambda t: t[1])[:top])
    return TermSearch(
        component=component,
        terms=tuple(terms[j] for j in chosen),
        amplitudes=tuple(float(a) for a in amplitudes),
        cv_before=base.error,
        cv_after=final.error,
        frequency=frequency,
        ambiguous=tuple(tuple(terms[i].formula for i in idx if i != j) for j, idx in zip(chosen, same)),
        ranking=ranking,
        candidates=len(terms),
    )


def _nonzero(X, rtol=1e-9):
    """Per candidate, whether its column is not zero: above ``rtol`` times the largest column's norm. A
    part whose row vanishes in the component's frame (``q_normal`` on F_T: -q sin delta cos delta + q cos
    delta sin delta) leaves round-off, which least squares would fit with a huge amplitude."""
    norms = np.linalg.norm(X, axis=1)
    return norms > rtol * max(float(norms.max(initial=0.0)), 1e-300)


def _collinear(X, j, threshold=0.99):
    """The candidates whose column correlates with column ``j`` by at least ``threshold`` (``j`` included)."""
    norms = np.linalg.norm(X, axis=1)
    ok = _nonzero(X)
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
        picked, _, _, _ = _forward(X[:, idx], y[idx], new_test, fold, sst * idx.size / y.size, len(same), min_gain, min_z)
        firsts.append(picked)
    return tuple(float(np.mean([np.isin(p, group).any() for p in firsts])) for group in same)
