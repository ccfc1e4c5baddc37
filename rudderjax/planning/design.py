"""Optimal captive-test designs from the tests' information blocks (:mod:`.information`), by a design
criterion (:mod:`.criteria`: :class:`~rudderjax.planning.criteria.V` by default, ``ARel``, ``D``, ``Ds``).

Selection (:func:`select_tests`): greedy, adding at each step the affordable test with the largest gain per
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
import math

import numpy as np

from .criteria import BoundCriterion, Criterion, V, identifiable_values
from .information import Information

__all__ = [
    "Design",
    "select_tests",
    "evaluate_design",
    "relaxed",
    "random_design",
    "stratified_design",
]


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


def _gains(groups: _Groups, C: np.ndarray, crit: BoundCriterion, n: int) -> np.ndarray:
    """Per candidate, the criterion's decrease if it were added to the design of covariance C (exact,
    :mod:`.criteria`): every gain needs only the b x b blocks of the test's support."""
    out = np.empty(n)
    Ce = _extended(C)
    G = crit.second(C)
    Ge = None if G is None else _extended(G)
    for members, S, R in groups.groups:
        Rt = np.swapaxes(R, 1, 2)
        K = np.eye(S.shape[1]) + R @ Ce[S[:, :, None], S[:, None, :]] @ Rt
        Z = None if Ge is None else R @ Ge[S[:, :, None], S[:, None, :]] @ Rt
        out[members] = crit.gain(K, Z)
    return out


def _gain_one(info: Information, C, G, crit: BoundCriterion, t: int) -> float:
    """The gain of :func:`_gains` for candidate t alone (G: ``crit.second(C)``)."""
    s, R = info.support[t], info.factor[t]
    K = np.eye(R.shape[0]) + R @ C[np.ix_(s, s)] @ R.T
    Z = None if G is None else R @ G[np.ix_(s, s)] @ R.T
    return float(crit.gain(K, Z))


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
    criterion: Criterion | None = None,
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
        criterion: the design criterion (:mod:`.criteria`; default :class:`~rudderjax.planning.criteria.V`);
        repeats: allow a test more than once; max_runs: with repeats, the most runs of any one test
            (default: no limit).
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
    crit = V() if criterion is None else criterion
    g = _Greedy(infos, [crit.bind(i, reference) for i in infos], budget, costs, cap, progress)
    g.fill()
    path_tests = list(g.order)
    exchanges, passes = g.exchange(max_passes) if exchange else (0, 0)
    g.refresh()
    return Design(
        counts=g.counts,
        order=g.order,
        value=float(np.mean([c.value(C) for c, C in zip(g.crits, g.Cs)])),
        path_tests=path_tests,
        path_variance=np.asarray(g.path_var),
        exchanges=exchanges,
        passes=passes,
    )


class _Greedy:
    """The design being built: per information its covariance C, the counts, the order, the cost spent."""

    def __init__(self, infos, crits, budget, costs, cap, progress):
        self.infos, self.crits, self.budget, self.costs, self.cap, self.progress = infos, crits, budget, costs, cap, progress
        self.n = len(infos[0].tests)
        self.groups = [_Groups(i) for i in infos]
        self.Cs = [np.linalg.inv(i.prior) for i in infos]
        self.counts = np.zeros(self.n, int)
        self.order, self.path_var, self.spent = [], [], 0.0

    def all_gains(self):
        return np.mean([_gains(g, C, c, self.n) for g, C, c in zip(self.groups, self.Cs, self.crits)], axis=0)

    def add(self, t):
        for j, i in enumerate(self.infos):
            self.Cs[j] = _update(self.Cs[j], i, t, +1.0)
        self.counts[t] += 1
        self.spent += self.costs[t]

    def remove(self, t):
        for j, i in enumerate(self.infos):
            self.Cs[j] = _update(self.Cs[j], i, t, -1.0)
        self.counts[t] -= 1
        self.spent -= self.costs[t]

    def affordable(self):
        return (self.costs <= self.budget - self.spent + 1e-9) & (self.counts < self.cap)

    def refresh(self):
        """C recomputed from the counts (the rank updates drift)."""
        for j, i in enumerate(self.infos):
            self.Cs[j] = np.linalg.inv(i.total(self.counts))

    def fill(self):
        """Greedy to the budget, lazily (Minoux): a test's gain only shrinks as the plan grows (exactly
        so for D), so the stale gains bound the fresh ones; a test is taken when its fresh gain per cost
        is still the largest bound."""
        costs = self.costs
        bound = self.all_gains() / costs
        while True:
            ok = self.affordable()
            if not ok.any():
                return
            b = np.where(ok, bound, -np.inf)
            seconds = [c.second(C) for C, c in zip(self.Cs, self.crits)]
            while True:
                t = int(np.argmax(b))
                fresh = np.mean([_gain_one(i, C, G, c, t) for i, C, G, c in zip(self.infos, self.Cs, seconds, self.crits)])
                b[t] = bound[t] = float(fresh) / costs[t]
                if b[t] >= np.max(np.delete(b, t), initial=-np.inf) * (1 - 1e-12):
                    break
            self.add(t)
            self.order.append(t)
            self.path_var.append(np.diag(self.Cs[0]).copy())
            if len(self.order) % 25 == 0:
                self.refresh()
                if self.progress:
                    self.progress(f"greedy: {len(self.order)} tests, cost {self.spent:g} of {self.budget:g}")

    def exchange(self, max_passes):
        """Exchange passes (Fedorov, one test at a time) until one changes nothing: (exchanges, passes)."""
        exchanges, passes = 0, 0
        for passes in range(1, max_passes + 1):
            changed = 0
            for pos in range(len(self.order)):
                t_out = self.order[pos]
                self.remove(t_out)
                g = np.where(self.affordable(), self.all_gains(), -np.inf)
                t_in = int(np.argmax(g))
                if t_in != t_out and g[t_in] > g[t_out] * (1 + 1e-9) + 1e-15:
                    self.add(t_in)
                    self.order[pos] = t_in
                    changed += 1
                else:
                    self.add(t_out)
            self.refresh()
            self.fill()  # with costs, an exchange can leave room for one more test
            exchanges += changed
            if self.progress:
                self.progress(f"exchange pass {passes}: {changed} tests replaced")
            if not changed:
                break
        return exchanges, passes


def relaxed(
    info: Information,
    budget: float,
    counts,
    *,
    criterion: Criterion | None = None,
    repeats: bool = False,
    max_runs: int | None = None,
    costs=None,
    iterations: int = 60,
    reference: Information | None = None,
) -> dict:
    """The continuous relaxation by Frank-Wolfe from the design ``counts``: its lower bound on every
    design of ``budget``, and the efficiency of ``counts`` against it (module docstring)."""
    crit = (V() if criterion is None else criterion).bind(info, reference)
    n = len(info.tests)
    costs = np.ones(n) if costs is None else np.asarray(costs, float)
    cap = run_cap(repeats, max_runs)
    groups = _Groups(info)
    w = np.asarray(counts, float)

    def phi(w):
        F = info.total(w)
        return crit.value(np.linalg.inv(F), F)

    def grad(w):
        Be = _extended(crit.gradient_matrix(np.linalg.inv(info.total(w))))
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
    efficiency = crit.efficiency(value0, bound)
    return {
        "plan": value0,
        "relaxed": value,
        "bound": float(bound),
        "efficiency": float(min(efficiency, 1.0)),
        "criterion": crit.name,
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
