"""Optimal captive-test designs from the tests' information blocks (:mod:`.information`).

Criteria (all minimised; C = F^-1 the predicted covariance of a design with information F):

* ``"A-rel"``: the mean over the *target* values of (SE_i / max(|theta_i|, 0.05))^2, the
  relative variance in the calibration's own identifiability measure (a value is identifiable when that
  ratio is below 5 %), the targets the values identifiable with the reference programme (the paper's);
* ``"V"`` (default): the mean predicted variance of the forces over every candidate's samples, in units of the
  noise (V- or I-optimality: tr(M C) with M the information of the whole pool per sample): the
  criterion for a plan that must *predict* the tests it leaves out;
* ``"D"``: -log det F (every parameter; a change of units does not change the choice);
* ``"Ds"``: log det C[T, T] for chosen coefficients T (glob patterns, e.g. ``"lateral.K_m"``): the
  other values are nuisance parameters.

Selection (:func:`design`): greedy, adding at each step the affordable test with the largest gain per
unit cost, the gain exact by a block (Woodbury) update of C on the test's support (its factor R_t:
K = I + R_t C_SS R_t^T, C <- C - C_:S R_t^T K^-1 R_t C_S:); then exchange passes (each test of the plan
taken out in turn and the best affordable test put in its place, Fedorov's exchange one test at a time)
until a pass changes nothing. ``repeats=True`` lets a test be chosen again (a repeated run: independent
noise, its information added twice), ``max_runs`` caps the runs of any one test. ``robust``: the
criterion averaged over several prior sets (:func:`rudderjax.planning.prior_draws`), each with its own C.

Certificate (:func:`relaxed`): the continuous relaxation (weights 0 <= w_t <= 1, or 0 <= w_t <= max_runs
with repeats, sum c_t w_t <= budget) is convex in w; Frank-Wolfe from the plan gives a lower bound on its
optimum from the duality gap, which is also a lower bound on every plan of that budget. The plan's
efficiency is phi_bound / phi_plan for A-rel and V, and exp(-(phi_plan - phi_bound) / q) for D and Ds (q the
number of values the criterion counts): 1 would be optimal, 0.95 is within 5 % of any plan.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import math

import numpy as np

from ..parameters import IDENTIFIABLE_FLOOR, identifiable
from .information import Information

__all__ = [
    "CRITERIA",
    "Criterion",
    "criterion",
    "Design",
    "select_tests",
    "evaluate_design",
    "relaxed",
    "random_design",
    "stratified_design",
]

CRITERIA = ("A-rel", "V", "D", "Ds")


@dataclasses.dataclass(frozen=True)
class Criterion:
    """A criterion on one :class:`Information`: its kind, the weights of A-rel (per parameter, 0 off
    the targets) and the targets of Ds (indices)."""

    kind: str
    weights: np.ndarray
    targets: np.ndarray
    matrix: np.ndarray | None = None

    @property
    def q(self) -> int:
        """The number of values the criterion counts."""
        if self.kind in ("A-rel", "V"):
            return int(np.count_nonzero(self.weights))
        return int(self.targets.size)

    def value(self, C: np.ndarray, F: np.ndarray | None = None) -> float:
        if self.kind == "A-rel":
            return float(np.sum(self.weights * np.diag(C)))
        if self.kind == "V":
            return float(np.sum(self.matrix * C))
        if self.kind == "D":
            sign, logdet = np.linalg.slogdet(np.linalg.inv(C) if F is None else F)
            return -float(logdet)
        return float(np.linalg.slogdet(C[np.ix_(self.targets, self.targets)])[1])


def reference_identifiable(info: Information, reference: Information | None = None) -> np.ndarray:
    """The values identifiable with the reference programme (default: every candidate of ``info`` once)."""
    ref = info if reference is None else reference
    C = np.linalg.inv(ref.total(np.ones(len(ref.tests))))
    return identifiable_values(ref, C)


def identifiable_values(info: Information, C: np.ndarray, counts=None) -> np.ndarray:
    """Per value: reached by the design's data (``counts`` of each candidate; default every one) and
    identifiable with the covariance ``C`` (:func:`rudderjax.parameters.identifiable`)."""
    se = np.sqrt(np.clip(np.diag(C), 0, None))
    reached = info.data_diagonal > 0 if counts is None else _reached(info, counts)
    return identifiable(se, info.theta) & reached


def _reached(info: Information, counts) -> np.ndarray:
    out = np.zeros(info.p, bool)
    for t in np.flatnonzero(np.asarray(counts)):
        out[info.support[t][np.any(info.factor[t] != 0, axis=0)]] = True
    return out


def criterion(info: Information, kind: str = "V", *, targets=None, reference: Information | None = None) -> Criterion:
    """The criterion ``kind`` on ``info`` (module docstring); ``targets``: glob patterns of the Ds coefficients."""
    if kind not in CRITERIA:
        raise ValueError(f"criterion must be one of {list(CRITERIA)}, got {kind!r}")
    ident = reference_identifiable(info, reference)
    if kind == "A-rel":
        w = np.where(ident, 1.0 / np.maximum(np.abs(info.theta), IDENTIFIABLE_FLOOR) ** 2, 0.0)
        return Criterion(kind, w / max(int(ident.sum()), 1), np.flatnonzero(ident))
    if kind == "V":
        M = info.total(np.ones(len(info.tests))) - info.prior
        return Criterion(kind, np.diag(M) > 0, np.arange(info.p), matrix=M / max(int(np.sum(info.samples)), 1))
    if kind == "D":
        return Criterion(kind, np.zeros(info.p), np.arange(info.p))
    if not targets:
        raise ValueError("criterion Ds needs the coefficients of interest (targets, e.g. ['lateral.K_m'])")
    coefficient = [n.split("@")[0] for n in info.names]
    pick = np.asarray([any(fnmatch.fnmatchcase(c, pat) for pat in targets) for c in coefficient])
    if not pick.any():
        raise ValueError(f"no designed coefficient matches {list(targets)}; they are e.g. {sorted(set(coefficient))[:6]}")
    pick &= ident
    if not pick.any():
        raise ValueError(f"no value of {list(targets)} is identifiable even with every candidate test")
    return Criterion(kind, np.zeros(info.p), np.flatnonzero(pick))


class _Groups:
    """The candidates' factors padded to a few common sizes (batched gains without one pass per test)."""

    def __init__(self, info: Information):
        sizes = np.asarray([s.size for s in info.support])
        width = np.maximum(8, 8 * np.ceil(sizes / 8).astype(int))
        self.groups = []
        for b in np.unique(width):
            members = np.flatnonzero(width == b)
            S = np.full((members.size, b), info.p)  # the padding points at a zero row and column of C
            R = np.zeros((members.size, b, b))
            for j, t in enumerate(members):
                s, f = info.support[t], info.factor[t]
                S[j, : s.size] = s
                R[j, : f.shape[0], : s.size] = f
            self.groups.append((members, S, R))


def _extended(C):
    p = C.shape[0]
    out = np.zeros((p + 1, p + 1))
    out[:p, :p] = C
    return out


def _gains(groups: _Groups, C: np.ndarray, crit: Criterion, n: int) -> np.ndarray:
    """Per candidate, the criterion's decrease if it were added to the design of covariance C (exact).

    With K = I + R C_SS R^T (R the test's factor, S its support): D gains log det K; A-rel gains
    tr(K^-1 R G_SS R^T), G = C W C (V: G = C M C); Ds gains log det K - log det(K - R H_SS R^T), H = C_:T C_TT^-1 C_T:
    (the matrix determinant lemma), so every gain needs only the b x b blocks of the support."""
    out = np.empty(n)
    Ce = _extended(C)
    if crit.kind != "D":
        Ge = _extended(_second(C, crit))
    for members, S, R in groups.groups:
        Rt = np.swapaxes(R, 1, 2)
        K = np.eye(S.shape[1]) + R @ Ce[S[:, :, None], S[:, None, :]] @ Rt
        if crit.kind == "D":
            out[members] = np.linalg.slogdet(K)[1]
            continue
        Z = R @ Ge[S[:, :, None], S[:, None, :]] @ Rt
        if crit.kind in ("A-rel", "V"):
            out[members] = np.trace(np.linalg.solve(K, Z), axis1=1, axis2=2)
        else:
            out[members] = np.linalg.slogdet(K)[1] - np.linalg.slogdet(K - Z)[1]
    return out


def _second(C, crit: Criterion):
    """G = C W C (A-rel) or H = C_:T C_TT^-1 C_T: (Ds) of :func:`_gains`; None for D."""
    if crit.kind == "A-rel":
        return (C * crit.weights[None, :]) @ C
    if crit.kind == "V":
        return C @ crit.matrix @ C
    if crit.kind == "Ds":
        T = crit.targets
        return C[:, T] @ np.linalg.solve(C[np.ix_(T, T)], C[T, :])
    return None


def _gain_one(info: Information, C, G, crit: Criterion, t: int) -> float:
    """The gain of :func:`_gains` for candidate t alone (G from :func:`_second`)."""
    s, R = info.support[t], info.factor[t]
    K = np.eye(R.shape[0]) + R @ C[np.ix_(s, s)] @ R.T
    if crit.kind == "D":
        return float(np.linalg.slogdet(K)[1])
    Z = R @ G[np.ix_(s, s)] @ R.T
    if crit.kind in ("A-rel", "V"):
        return float(np.trace(np.linalg.solve(K, Z)))
    return float(np.linalg.slogdet(K)[1] - np.linalg.slogdet(K - Z)[1])


def _update(C, info: Information, t: int, sign: float = 1.0):
    """C after adding (sign +1) or removing (-1) test t: the block Woodbury update."""
    s, R = info.support[t], info.factor[t]
    Q = C[:, s] @ R.T
    K = np.eye(R.shape[0]) + sign * (R @ C[np.ix_(s, s)] @ R.T)
    return C - sign * Q @ np.linalg.solve(K, Q.T)


@dataclasses.dataclass
class Design:
    """A design: ``counts`` per candidate (0, 1, or more with repeats), the tests in the order chosen,
    the criterion's value, and the greedy path (per step: the test added and diag C after it)."""

    counts: np.ndarray
    order: list
    value: float
    path_tests: list
    path_variance: np.ndarray
    exchanges: int = 0
    passes: int = 0


def run_cap(repeats: bool, max_runs: int | None) -> float:
    """The most runs of one test: 1 without repeats, ``max_runs`` (default unlimited) with them."""
    if max_runs is None:
        return np.inf if repeats else 1
    if not repeats:
        raise ValueError("max_runs needs repeats")
    try:
        whole = not isinstance(max_runs, (bool, np.bool_)) and math.isfinite(max_runs) and int(max_runs) == max_runs
    except TypeError:
        whole = False
    if not whole or max_runs < 1:
        raise ValueError(f"max_runs must be a whole number >= 1, got {max_runs!r}")
    return int(max_runs)


def budget_error(budget: float, total: float, cap: float, repeats: bool, what: str) -> str:
    """The message for a budget above every candidate's cost, ``cap`` runs each."""
    runs = "" if cap == 1 else f" run {cap:g} times"
    more = "allow more runs of a test (--max-runs)" if repeats else "allow repeats"
    return f"budget {budget:g} exceeds the cost of every {what} together{runs} ({cap * total:g}); {more}"


def select_tests(
    infos,
    budget: float,
    *,
    kind: str = "V",
    targets=None,
    repeats: bool = False,
    max_runs: int | None = None,
    costs=None,
    exchange: bool = True,
    max_passes: int = 10,
    reference: Information | None = None,
    progress=None,
) -> Design:
    """Choose tests for ``budget`` (module docstring).

    Args:
        infos: one :class:`Information`, or several (the robust criterion: the same candidates at
            several prior sets; the criterion averaged over them).
        budget: the total cost allowed (with unit costs, the number of tests).
        kind, targets: the criterion (:func:`criterion`); repeats: allow a test more than once;
        max_runs: with repeats, the most runs of any one test (default: no limit).
        costs: per candidate, its cost (default 1 each); exchange: run the exchange passes.
        reference: the programme whose identifiable values A-rel targets (default: every candidate).
        progress: a callable given a line now and then.
    """
    infos = [infos] if isinstance(infos, Information) else list(infos)
    n = len(infos[0].tests)
    costs = np.ones(n) if costs is None else np.asarray(costs, float)
    if costs.shape != (n,) or not np.all(np.isfinite(costs) & (costs > 0)):
        raise ValueError("costs must be one finite number > 0 per candidate test")
    if not (np.isfinite(budget) and budget >= costs.min()):
        raise ValueError(f"budget {budget!r} is below the cheapest test's cost {costs.min():g}")
    cap = run_cap(repeats, max_runs)
    if budget > cap * costs.sum():
        raise ValueError(budget_error(budget, costs.sum(), cap, repeats, "candidate"))
    crits = [criterion(i, kind, targets=targets, reference=reference) for i in infos]
    groups = [_Groups(i) for i in infos]
    Cs = [np.linalg.inv(i.prior) for i in infos]
    counts = np.zeros(n, int)
    order, path_var = [], []
    spent = 0.0

    def all_gains():
        return np.mean([_gains(g, C, c, n) for g, C, c in zip(groups, Cs, crits)], axis=0)

    def add(t):
        nonlocal spent
        for j, i in enumerate(infos):
            Cs[j] = _update(Cs[j], i, t, +1.0)
        counts[t] += 1
        spent += costs[t]

    def remove(t):
        nonlocal spent
        for j, i in enumerate(infos):
            Cs[j] = _update(Cs[j], i, t, -1.0)
        counts[t] -= 1
        spent -= costs[t]

    def fill():
        """Greedy to the budget, lazily (Minoux): a test's gain only shrinks as the plan grows (exactly
        so for D), so the stale gains bound the fresh ones; a test is taken when its fresh gain per cost
        is still the largest bound."""
        bound = all_gains() / costs
        while True:
            ok = (costs <= budget - spent + 1e-9) & (counts < cap)
            if not ok.any():
                return
            b = np.where(ok, bound, -np.inf)
            seconds = [_second(C, c) for C, c in zip(Cs, crits)]
            while True:
                t = int(np.argmax(b))
                fresh = float(np.mean([_gain_one(i, C, G, c, t) for i, C, G, c in zip(infos, Cs, seconds, crits)])) / costs[t]
                b[t] = bound[t] = fresh
                if fresh >= np.max(np.delete(b, t), initial=-np.inf) * (1 - 1e-12):
                    break
            add(t)
            order.append(t)
            path_var.append(np.diag(Cs[0]).copy())
            if len(order) % 25 == 0:
                _refresh()
                if progress:
                    progress(f"greedy: {len(order)} tests, cost {spent:g} of {budget:g}")

    def _refresh():  # the rank updates drift; recompute C from the counts now and then
        for j, i in enumerate(infos):
            Cs[j] = np.linalg.inv(i.total(counts))

    fill()
    path_tests = list(order)
    exchanges, passes = 0, 0
    if exchange:
        for passes in range(1, max_passes + 1):
            changed = 0
            for pos in range(len(order)):
                t_out = order[pos]
                remove(t_out)
                ok = (costs <= budget - spent + 1e-9) & (counts < cap)
                g = np.where(ok, all_gains(), -np.inf)
                t_in = int(np.argmax(g))
                if t_in != t_out and g[t_in] > g[t_out] * (1 + 1e-9) + 1e-15:
                    add(t_in)
                    order[pos] = t_in
                    changed += 1
                else:
                    add(t_out)
            _refresh()
            fill()  # with costs, an exchange can leave room for one more test
            exchanges += changed
            if progress:
                progress(f"exchange pass {passes}: {changed} tests replaced")
            if not changed:
                break
    _refresh()
    value = float(np.mean([c.value(C) for c, C in zip(crits, Cs)]))
    return Design(
        counts=counts,
        order=order,
        value=value,
        path_tests=path_tests,
        path_variance=np.asarray(path_var),
        exchanges=exchanges,
        passes=passes,
    )


def relaxed(
    info: Information,
    budget: float,
    counts,
    *,
    kind: str = "V",
    targets=None,
    repeats: bool = False,
    max_runs: int | None = None,
    costs=None,
    iterations: int = 60,
    reference: Information | None = None,
) -> dict:
    """The continuous relaxation by Frank-Wolfe from the design ``counts``: its lower bound on every
    design of ``budget``, and the efficiency of ``counts`` against it (module docstring)."""
    crit = criterion(info, kind, targets=targets, reference=reference)
    n = len(info.tests)
    costs = np.ones(n) if costs is None else np.asarray(costs, float)
    cap = run_cap(repeats, max_runs)
    groups = _Groups(info)
    w = np.asarray(counts, float)

    def phi(w):
        F = info.total(w)
        return crit.value(np.linalg.inv(F), F)

    def grad(w):
        C = np.linalg.inv(info.total(w))
        if crit.kind in ("A-rel", "V"):
            B = _second(C, crit)
        elif crit.kind == "D":
            B = C
        else:
            T = crit.targets
            B = C[:, T] @ np.linalg.solve(C[np.ix_(T, T)], C[T, :])
        Be = _extended(B)
        g = np.empty(n)
        for members, S, R in groups.groups:
            g[members] = -np.einsum("gkb,gbc,gkc->g", R, Be[S[:, :, None], S[:, None, :]], R)
        return g

    def vertex(g):
        s = np.zeros(n)
        ratio = g / costs
        room = budget  # the best vertex of {0 <= w <= cap, c.w <= budget}: the best gains per cost first
        for t in np.argsort(ratio):
            if ratio[t] >= 0 or room <= 0:
                break
            s[t] = min(cap, room / costs[t])
            room -= s[t] * costs[t]
        return s

    value0 = phi(w)
    value, bound = value0, -np.inf
    for _ in range(iterations):
        g = grad(w)
        s = vertex(g)
        gap = float(g @ (w - s))
        bound = max(bound, value - gap)
        if gap <= 1e-4 * abs(value):
            break
        lo, hi = 0.0, 1.0  # golden section on the segment
        r = (np.sqrt(5) - 1) / 2
        a, b = hi - r * (hi - lo), lo + r * (hi - lo)
        fa, fb = phi(w + a * (s - w)), phi(w + b * (s - w))
        for _ in range(14):
            if fa < fb:
                hi, b, fb = b, a, fa
                a = hi - r * (hi - lo)
                fa = phi(w + a * (s - w))
            else:
                lo, a, fa = a, b, fb
                b = lo + r * (hi - lo)
                fb = phi(w + b * (s - w))
        gamma = a if fa < fb else b
        new = phi(w + gamma * (s - w))
        if new < value:
            w, value = w + gamma * (s - w), new
    q = max(crit.q, 1)
    efficiency = bound / value0 if crit.kind in ("A-rel", "V") else float(np.exp(-(value0 - bound) / q))
    return {
        "plan": value0,
        "relaxed": value,
        "bound": float(bound),
        "efficiency": float(min(efficiency, 1.0)),
        "criterion": crit.kind,
        "counted_values": crit.q,
    }


def evaluate_design(info: Information, counts, reference: Information | None = None, ref_C=None) -> dict:
    """Predicted standard errors of a design against the reference programme's (default: every candidate
    once), over the values identifiable with the reference: the ratio's median, p90 and worst, and how many
    of those values the design still identifies."""
    ref = info if reference is None else reference
    ref_C = np.linalg.inv(ref.total(np.ones(len(ref.tests)))) if ref_C is None else ref_C
    ref_ident = identifiable_values(ref, ref_C)
    C = np.linalg.inv(info.total(counts))
    se, ref_se = np.sqrt(np.clip(np.diag(C), 0, None)), np.sqrt(np.clip(np.diag(ref_C), 0, None))
    ratio = se[ref_ident] / ref_se[ref_ident]
    ident = identifiable_values(info, C, counts)
    return {
        "tests": int(np.sum(counts)),
        "reference_identifiable": int(ref_ident.sum()),
        "identifiable": int((ident & ref_ident).sum()),
        "se_ratio_median": float(np.median(ratio)),
        "se_ratio_p90": float(np.percentile(ratio, 90)),
        "se_ratio_worst": float(np.max(ratio)),
        "stderr": se,
    }


def random_design(n: int, budget: float, rng, costs=None) -> np.ndarray:
    """Counts of a random programme: candidates in random order, each taken while the budget allows."""
    costs = np.ones(n) if costs is None else np.asarray(costs, float)
    counts, room = np.zeros(n, int), float(budget)
    for t in rng.permutation(n):
        if costs[t] <= room + 1e-9:
            counts[t], room = 1, room - costs[t]
    return counts


def stratified_design(tests, budget: float, costs=None) -> np.ndarray:
    """Counts of a "paper-like" programme: each test type's share of the budget in proportion to its share
    of the candidates (largest remainders, so that the shares fill the budget), the tests of a type taken
    evenly through the candidates' order."""
    n = len(tests)
    costs = np.ones(n) if costs is None else np.asarray(costs, float)
    types = np.asarray([t.test_type for t in tests])
    kinds = list(dict.fromkeys(types))
    members = {k: np.flatnonzero(types == k) for k in kinds}
    mean_cost = {k: float(np.mean(costs[members[k]])) for k in kinds}
    share = {k: budget * members[k].size / n / mean_cost[k] for k in kinds}
    take = {k: min(int(np.floor(share[k])), members[k].size) for k in kinds}
    for k in sorted(kinds, key=lambda k: share[k] - np.floor(share[k]), reverse=True):
        room = budget - sum(take[j] * mean_cost[j] for j in kinds)
        if take[k] < members[k].size and mean_cost[k] <= room + 1e-9:
            take[k] += 1
    counts = np.zeros(n, int)
    for k in kinds:
        if take[k]:
            counts[members[k][np.linspace(0, members[k].size - 1, take[k]).round().astype(int)]] = 1
    while float(costs @ counts) > budget + 1e-9:  # uneven costs within a type: drop the last test chosen
        counts[np.flatnonzero(counts)[-1]] = 0
    return counts
