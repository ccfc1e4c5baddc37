"""A test plan: the chosen tests per ukc with the predicted standard errors that justify them, and its file.

:func:`plan_tests` builds the candidates' information (:mod:`.information`), chooses the plan
(:func:`rudderjax.planning.design.design`), certifies it against the relaxed design and compares it,
coefficient by coefficient, with the full paper programme, with random programmes of the same budget
and with a stratified "paper-like" programme (each test type in the paper's proportion). Every
comparison is at the same noise in newtons.

Plan file (``plan.csv``), one row per test run (a repeated test is a second row): ``ukc``,
``test_type`` and the parameters of :data:`rudderjax.programme.PARAMETERS` (empty where the family does
not use one), then ``order`` (the greedy's rank; information only). :func:`read_plan` checks every cell
and names the file, line and column of a bad one.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from ..io import InputError, finite_cell, read_csv_rows
from ..programme import PARAMETERS, TEST_TYPES, CaptiveTest, programme
from .criteria import Criterion, Ds, V, identifiable_values
from .design import (
    budget_error,
    evaluate_design,
    random_design,
    relaxed,
    run_cap,
    select_tests,
    stratified_design,
)
from .information import candidate_information, prior_draws

__all__ = ["PlanResult", "plan_tests", "write_plan", "read_plan", "PLAN_COLUMNS"]

PLAN_COLUMNS = ("ukc", "test_type", *PARAMETERS, "order")


@dataclasses.dataclass
class PlanResult:
    """A plan per ukc: ``tests`` {ukc: [CaptiveTest, ...] in the order chosen (repeats repeated)} and
    ``report`` {ukc: dict} (the numbers of report.json), ``information`` {ukc: the pool's Information}."""

    tests: dict
    report: dict
    information: dict


def plan_tests(
    ship,
    budget: float,
    *,
    prior=None,
    ukc=(1.0,),
    criterion: Criterion | None = None,
    pool: str = "paper",
    reference: str = "paper",
    repeats: bool = False,
    max_runs: int | None = None,
    costs: dict | None = None,
    robust: int = 0,
    noise=None,
    exchange_passes: int = 2,
    random_programmes: int = 20,
    seed: int = 0,
    torque_model: str = "5.3",
    knot_step_deg: float = 15.0,
    smoothness: float = 0.01,
    progress=None,
) -> PlanResult:
    """Plan ``budget`` tests per ukc (module docstring).

    Args:
        ship: the ship; prior: a coefficient set or per-ukc collection (default: the ship's set).
        budget: the cost allowed per ukc (the number of tests with unit costs).
        criterion: the design criterion (:mod:`rudderjax.planning.criteria`): ``V()`` (default), ``ARel()``,
            ``D()`` or ``Ds(targets)`` (the coefficients of interest as glob patterns).
        pool: the candidates, a programme of :func:`rudderjax.programme.programme`: "paper" (418 tests),
            "dense" (about 2,000) or "small" (30).
        reference: the full programme the plan is compared with and whose identifiable values A-rel
            targets: "paper" (default) or "pool" (every candidate once).
        repeats: allow a test to be run more than once; max_runs: with repeats, the most runs of one test.
        costs: cost per test type (e.g. ``{"yaw": 2.0}``; the others 1).
        robust: 0, or the number of prior draws (:func:`rudderjax.planning.prior_draws`) the criterion is
            averaged over.
        noise: sigma of F_X, F_Y [N] and F_Q [N m] (default: 2 % of the rms over the paper programme).
        exchange_passes: the most exchange passes; random_programmes: how many random programmes to compare.
        torque_model, knot_step_deg, smoothness: as the calibration's.
        progress: a callable given a line now and then.
    """
    say = progress or (lambda _m: None)
    criterion = V() if criterion is None else criterion
    costs = _checked(budget, pool, reference, costs, repeats, max_runs)
    options = dict(torque_model=torque_model, knot_step_deg=knot_step_deg, smoothness=smoothness)
    out_tests, out_report, infos = {}, {}, {}
    for u in ukc:
        say(f"ukc {u:g}: information of the {pool} pool at the prior")
        info = candidate_information(ship, pool, prior=prior, ukc=u, noise=noise, **options)
        same = pool == "paper" or reference == "pool"
        ref = info if same else candidate_information(ship, "paper", prior=prior, ukc=u, noise=info.noise, **options)
        cost = np.asarray([costs.get(t.test_type, 1.0) for t in info.tests])
        members = [info]
        if robust:
            for k, c in enumerate(prior_draws(info.coefficients, robust, seed=seed)):
                say(f"ukc {u:g}: prior draw {k + 1} of {robust}")
                members.append(candidate_information(ship, info.tests, prior=c, ukc=u, noise=info.noise, **options))
        kw = dict(criterion=criterion, repeats=repeats, max_runs=max_runs, costs=cost, reference=ref)
        d = select_tests(members, budget, exchange=exchange_passes > 0, max_passes=max(exchange_passes, 1), progress=say, **kw)
        say(f"ukc {u:g}: {int(d.counts.sum())} tests chosen; certificate (relaxed design)")
        cert = relaxed(info, budget, d.counts, **kw)
        report = _compare(info, ref, d, budget, cost, random_programmes, seed)
        targets = list(criterion.targets) if isinstance(criterion, Ds) else []
        report.update(ukc=float(u), budget=float(budget), criterion=criterion.name, targets=targets, pool=pool)
        report.update(repeats=bool(repeats), max_runs=None if max_runs is None else int(max_runs), robust=int(robust))
        report.update(
            costs={t: costs.get(t, 1.0) for t in TEST_TYPES},
            noise_newtons={"F_X": float(info.noise[0]), "F_Y": float(info.noise[1]), "F_Q": float(info.noise[2])},
            certificate=cert,
            exchanges=d.exchanges,
            exchange_passes=d.passes,
        )
        out_tests[float(u)] = [info.tests[t] for t in d.order]
        out_report[float(u)] = report
        infos[float(u)] = info
    return PlanResult(tests=out_tests, report=out_report, information=infos)


def _checked(budget, pool, reference, costs, repeats, max_runs) -> dict:
    """The cost per test type (the others 1), after checking the pool, the reference, the costs and that the
    budget does not exceed every test of the pool (``max_runs`` runs each with repeats)."""
    if pool not in ("paper", "dense", "small"):
        raise ValueError(f"pool must be 'paper', 'dense' or 'small', got {pool!r}")
    if reference not in ("paper", "pool"):
        raise ValueError(f"reference must be 'paper' or 'pool', got {reference!r}")
    costs = dict(costs or {})
    unknown = [k for k in costs if k not in TEST_TYPES]
    if unknown:
        raise ValueError(f"costs: unknown test type(s) {unknown}; choose from {list(TEST_TYPES)}")
    if any(not (math.isfinite(v) and v > 0) for v in costs.values()):
        raise ValueError(f"costs must be finite numbers > 0, got {costs}")
    cap = run_cap(repeats, max_runs)
    total = sum(costs.get(t.test_type, 1.0) for t in programme(pool))
    if budget > cap * total:
        raise ValueError(budget_error(budget, total, cap, repeats, f"test of the {pool} pool"))
    return costs


def _summary(ev: dict) -> dict:
    return {k: v for k, v in ev.items() if k != "stderr"}


def _compare(info, ref, d, budget, cost, random_programmes, seed) -> dict:
    """The plan against the full paper programme, random programmes and a stratified one (module docstring)."""
    ref_C = np.linalg.inv(ref.total(np.ones(len(ref.tests))))
    plan = evaluate_design(info, d.counts, ref, ref_C)
    rng = np.random.default_rng(seed)
    randoms = [
        evaluate_design(info, random_design(len(info.tests), budget, rng, cost), ref, ref_C) for _ in range(random_programmes)
    ]
    strat = evaluate_design(info, stratified_design(info.tests, budget, cost), ref, ref_C)
    ref_se = np.sqrt(np.diag(ref_C))
    random_se = np.median([r["stderr"] for r in randoms], axis=0) if randoms else np.full(info.p, np.nan)
    ref_ident = identifiable_values(ref, ref_C)
    path = []
    for k, var in enumerate(d.path_variance, start=1):  # the SE ratio against the number of tests, along the greedy
        r = np.sqrt(np.clip(var[ref_ident], 0, None)) / ref_se[ref_ident]
        path.append({"tests": k, "median": float(np.median(r)), "p90": float(np.percentile(r, 90))})
    per_type = {}
    for t in d.order:
        per_type[info.tests[t].test_type] = per_type.get(info.tests[t].test_type, 0) + 1
    med = lambda key: float(np.median([r[key] for r in randoms])) if randoms else float("nan")  # noqa: E731
    return {
        "tests": int(d.counts.sum()),
        "cost": float(cost @ d.counts),
        "repeated_runs": int(np.sum(np.maximum(d.counts - 1, 0))),
        "per_test_type": per_type,
        "full_programme": {"tests": len(ref.tests), "identifiable": int(ref_ident.sum())},
        "plan": _summary(plan),
        "random": {
            "programmes": random_programmes,
            "median_of_medians": med("se_ratio_median"),
            "median_p90": med("se_ratio_p90"),
            "median_identifiable": med("identifiable"),
            "runs": [_summary(r) for r in randoms],
        },
        "stratified": _summary(strat),
        "improvement_over_random_median": 1.0 - plan["se_ratio_median"] / med("se_ratio_median") if randoms else None,
        "path": path,
        "coefficients": [
            {
                "name": n,
                "prior": float(v),
                "se_full": float(a),
                "se_plan": float(b),
                "se_random_median": float(c),
                "identifiable_full": bool(i),
            }
            for n, v, a, b, c, i in zip(info.names, info.theta, ref_se, plan["stderr"], random_se, ref_ident)
        ],
    }


def write_plan(path, tests: dict) -> None:
    """Write ``{ukc: [CaptiveTest, ...]}`` as a plan file (module docstring)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(PLAN_COLUMNS)
        for u, lst in tests.items():
            for k, t in enumerate(lst, start=1):
                w.writerow(
                    [repr(float(u)), t.test_type, *("" if getattr(t, p) is None else _cell(getattr(t, p)) for p in PARAMETERS), k]
                )


def _cell(x) -> str:
    return str(int(x)) if isinstance(x, (int, np.integer)) else repr(float(x))


def read_plan(path) -> dict:
    """Read a plan file: ``{ukc: [CaptiveTest, ...]}`` in file order.

    Raises:
        InputError: naming the file, line and column: a missing column, an unknown test type, a cell
            that is not a number, a parameter the family needs left empty or one it does not use given.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    header, rows, _ = read_csv_rows(path)
    missing = [c for c in ("ukc", "test_type", *PARAMETERS) if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {missing}; a plan has {list(PLAN_COLUMNS)}")
    if not rows:
        raise InputError(f"{path}: no tests")
    col = {h: j for j, h in enumerate(header)}
    out: dict = {}
    for line, row in rows:
        if len(row) != len(header):
            raise InputError(f"{path}, line {line}: {len(row)} cells but the header has {len(header)}")
        kind = row[col["test_type"]].strip()
        if kind not in TEST_TYPES:
            raise InputError(f"{path}, line {line}, column 'test_type': {kind!r} is not one of {list(TEST_TYPES)}")
        values = {}
        for name in ("ukc", *PARAMETERS):
            cell = row[col[name]].strip()
            if cell == "" and name != "ukc":
                continue
            values[name] = finite_cell(path, line, name, cell)
        u = values.pop("ukc")
        if not 0 < u <= 10:
            raise InputError(f"{path}, line {line}, column 'ukc': {u:g} is outside (0, 10]")
        if "samples" in values:
            if values["samples"] != int(values["samples"]):
                raise InputError(f"{path}, line {line}, column 'samples': {values['samples']:g} is not a whole number")
            values["samples"] = int(values["samples"])
        try:
            test = CaptiveTest(kind, **values)
        except ValueError as e:
            raise InputError(f"{path}, line {line}: {e}") from None
        out.setdefault(float(u), []).append(test)
    return out
