"""Verification of a plan that no one can fake: simulated campaigns from hidden truths, fitted as a user would.

For each noise seed a hidden truth is drawn: the prior with smooth perturbations of ``perturbation``
(15 % by default, :func:`rudderjax.planning.prior_draws`) plus effects of the library with random shapes
(:func:`rudderjax.synthetic.with_effects`, ``effect_seed`` = the seed). For that truth the full paper
programme, the plan, ``randoms`` random programmes and a stratified "paper-like" programme of the
plan's size are simulated at the same noise in newtons (:func:`rudderjax.planning.default_noise` at the
prior unless given), and each is fitted with the calibration's default (:func:`rudderjax.fit_ukc`,
growth). Each fit is one task of the study runner (:mod:`rudderjax.app.runlog`: Dask distributed, resumable).

The programmes of one seed share their noise (common random numbers): every programme's campaign is
the rows of the full programme's campaign for the tests it has in common with it, and only a test
not in the full programme, or a second run of a test (a plan with repeats), gets noise of its own. This
is the comparison a tank would make had it run only the plan's tests, and it takes the noise the
programmes share out of their error ratios: with independent noise the ratio of two rms errors over
two seeds scatters by a factor of three at its 90th percentile (an F(2, 2) variate's square root)
even where the programmes are equally good.

Scored over the values the full programme identifies by its information at the prior
(:func:`rudderjax.planning.criteria.reference_identifiable`), at the fit's knots
(``relayout(fit, truth)``):

* per value, the rms over seeds of (fitted - truth) for each programme; the plan's against the full
  programme's: median and p90 of the ratio over the values; the same for every random programme (their
  median) and the stratified one;
* how many of those values each fit calls identifiable (mean over seeds);
* the +-2 SE coverage of the truth by the fit's reported standard errors;
* the held-out force rms: the fitted model against the truth over the full programme's samples
  (noise-free), per component, in units of the noise.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from .runlog import freeze

__all__ = ["verification_tasks", "run_task", "summarise", "shared_runs", "DEFAULT_EFFECTS", "PERTURBATION"]

DEFAULT_EFFECTS = ("cp_loading", "straightening_drift", "jet_swirl")
PERTURBATION = 0.15


def verification_tasks(
    *,
    ship: str,
    plan: str,
    ukc: float,
    seeds: int,
    randoms: int,
    pool: str = "paper",
    prior: str | None = None,
    effects=DEFAULT_EFFECTS,
    perturbation: float = PERTURBATION,
    noise=None,
    schedule: str = "growth",
    stratified: bool = True,
) -> list:
    """The task specs (JSON-able): one fit per seed and programme; ``pool`` is the full programme the plan
    is compared with and the source of the random and stratified programmes; ``schedule`` the fit's
    (the calibration's default, growth; a notebook's short run may take "graduated"); ``stratified``:
    include the stratified programme."""
    common = dict(
        ship=ship,
        plan=str(plan),
        ukc=float(ukc),
        pool=pool,
        prior=prior,
        effects=list(effects),
        perturbation=float(perturbation),
        noise=None if noise is None else [float(x) for x in noise],
        schedule=schedule,
    )
    names = ["full", "plan", *(["stratified"] if stratified else []), *(f"random-{k}" for k in range(randoms))]
    return [{**common, "seed": s, "programme": p} for s in range(seeds) for p in names]


def shared_runs(tasks: list, runs: list, size: int) -> list:
    """The runs of another verification (``runs``, its run log) that are tasks of this one (``tasks``) for any
    plan: the full programme's fits, and the random and stratified programmes' where that verification's
    plan had this one's ``size`` (tests at the task's ukc) - they depend on the plan only through its size.
    Everything else of the spec (ship, ukc, pool, prior, effects, perturbation, noise, schedule, seed,
    programme) must be equal. Returned as runs of ``tasks`` (their ``plan`` this one's, ``reused_from`` the
    other's); a task of the plan itself is never shared."""

    def key(spec):
        return freeze({k: v for k, v in spec.items() if k != "plan"})

    fields = [k for k in tasks[0] if k != "plan"] if tasks else []
    other = {}
    for r in runs:
        if r.get("programme") == "plan" or (r.get("programme") != "full" and r.get("tests") != size):
            continue
        other.setdefault(freeze({k: r.get(k) for k in fields}), r)
    out = []
    for t in tasks:
        r = other.get(key(t)) if t["programme"] != "plan" else None
        if r is not None:
            out.append({**r, "plan": t["plan"], "reused_from": r.get("reused_from", r.get("plan"))})
    return out


def _setup(spec):
    from ..coefficient_files import load_coefficients
    from ..model import select_coefficients
    from ..parameters import refine_tables
    from ..planning.information import default_noise
    from ..ship import load_ship

    ship = load_ship(spec["ship"])
    prior = load_coefficients(spec["prior"]) if spec["prior"] else None
    c = ship.coefficients if prior is None else prior
    c0 = refine_tables(select_coefficients(c, spec["ukc"]), 15.0)
    noise = default_noise(ship, prior, ukc=spec["ukc"]) if spec["noise"] is None else np.asarray(spec["noise"], float)
    return ship, c0, noise


def _truth(spec, c0):
    from ..planning.information import prior_draws
    from ..synthetic import with_effects

    truth = prior_draws(c0, 1, scale=spec["perturbation"], seed=10_000 + spec["seed"])[0]
    return with_effects(truth, [(e, 1.0) for e in spec["effects"]], seed=spec["seed"]) if spec["effects"] else truth


def _tests(spec):
    """(pool indices of the programme's tests, its tests not in the pool): a pool test run twice is listed
    twice; the full programme is the whole pool (the paper programme unless the plan came from another)."""
    from ..planning.design import random_design, stratified_design
    from ..planning.plan import read_plan
    from ..programme import programme

    pool = programme(spec["pool"])
    name = spec["programme"]
    if name == "full":
        return list(range(len(pool))), []
    plan = read_plan(spec["plan"])[spec["ukc"]]
    if name == "plan":
        where = {_key(t): i for i, t in enumerate(pool)}
        inside = [where[_key(t)] for t in plan if _key(t) in where]
        return inside, [t for t in plan if _key(t) not in where]
    if name == "stratified":
        counts = stratified_design(pool, len(plan))
    else:
        k = int(name.split("-")[1])
        counts = random_design(len(pool), len(plan), np.random.default_rng([spec["seed"], k]))
    return np.repeat(np.arange(len(pool)), counts).tolist(), []


def _key(test):
    """A test's parameters rounded to 9 digits: a plan file's test matched to the pool's."""
    return tuple(round(x, 9) if isinstance(x, float) else x for x in dataclasses.astuple(test))


def _campaign(spec, ship, truth, noise):
    """(the programme's campaign (module docstring: common random numbers), its number of tests, the full
    programme's campaign)."""
    from ..campaign import concatenate
    from ..programme import programme
    from ..synthetic import generate_campaign

    pool = programme(spec["pool"])
    full = generate_campaign(ship, truth, ukc=(spec["ukc"],), tests=pool, noise_newtons=noise, seed=spec["seed"])
    if spec["programme"] == "full":
        return full, len(pool), full
    inside, outside = _tests(spec)
    index = np.asarray([int(t.rsplit("-", 1)[1]) for t in full.test_id])  # pool index of each sample's test
    runs = np.bincount(np.asarray(inside, int), minlength=len(pool))
    parts = [full.select(runs[index] > 0)]
    extra = [pool[i] for i in np.repeat(np.arange(len(pool)), np.maximum(runs - 1, 0))] + list(outside)
    if extra:  # runs of their own: fresh noise, ids apart from the full programme's
        more = generate_campaign(ship, truth, ukc=(spec["ukc"],), tests=extra, noise_newtons=noise, seed=1_000_003 + spec["seed"])
        more = dataclasses.replace(more, test_id=np.asarray([f"extra-{t}" for t in more.test_id]))
        parts.append(more)
    return concatenate(parts), len(inside) + len(outside), full


def run_task(spec: dict) -> dict:
    """One fit of the verification (module docstring): the errors at the fit's knots, its standard errors
    and identifiable flags by value name, and the held-out force rms (in units of the noise)."""
    import jax.numpy as jnp

    from ..calibration import Growth, Staged, fit_ukc
    from ..model import evaluate
    from ..parameters import parameters, relayout

    ship, c0, noise = _setup(spec)
    truth = _truth(spec, c0)
    campaign, tests, full = _campaign(spec, ship, truth, noise)
    name = spec.get("schedule", "growth")
    res = fit_ukc(ship, campaign, ukc=spec["ukc"], schedule=Growth() if name == "growth" else Staged(name))
    true_values = np.asarray(parameters(relayout(res.coefficients, truth))[0])
    pts = [jnp.asarray(getattr(full, k)) for k in ("u", "v", "r", "n")]  # the full programme's samples
    delta = jnp.deg2rad(jnp.asarray(full.delta))
    fitted, real = evaluate(ship, res.coefficients, *pts, delta), evaluate(ship, truth, *pts, delta)
    rms = [
        float(np.sqrt(np.mean((np.asarray(getattr(fitted, k)) - np.asarray(getattr(real, k))) ** 2)) / noise[j])
        for j, k in enumerate(("F_X", "F_Y", "F_Q"))
    ]
    return {
        "tests": tests,
        "names": list(res.names),
        "error": (np.asarray(res.theta) - true_values).tolist(),
        "stderr": [None if not np.isfinite(s) else float(s) for s in res.stderr],
        "identifiable": np.asarray(res.identifiable, bool).tolist(),
        "heldout_rms": rms,
        "fit_seconds": float(res.seconds),
    }


def summarise(runs: list, targets: list) -> dict:
    """The verification's numbers (module docstring) from the finished ``runs``, over the value names
    ``targets`` (those the full programme identifies)."""
    by = {}
    for r in runs:
        by.setdefault(r["programme"], []).append(r)

    def rms_errors(rs):
        out = {}
        for name in targets:
            e = [r["error"][r["names"].index(name)] for r in rs if name in r["names"]]
            out[name] = float(np.sqrt(np.mean(np.square(e)))) if e else float("nan")
        return out

    def coverage(rs):
        hit = n = 0
        for r in rs:
            for name in targets:
                if name in r["names"]:
                    i = r["names"].index(name)
                    se = r["stderr"][i]
                    if se is not None and r["identifiable"][i]:
                        n += 1
                        hit += abs(r["error"][i]) <= 2 * se
        return hit / n if n else float("nan")

    def identifiable(rs):
        return float(
            np.mean(
                [sum(r["identifiable"][r["names"].index(nm)] for nm in targets if nm in r["names"]) / len(targets) for r in rs]
            )
        )

    full = rms_errors(by["full"])
    held_full = np.mean([r["heldout_rms"] for r in by["full"]], axis=0)
    out = {"values": len(targets), "targets": list(targets), "seeds": len(by["full"]), "programmes": {}}
    for name, rs in by.items():
        errs = rms_errors(rs)
        ratio = np.asarray([errs[n] / full[n] for n in targets if np.isfinite(errs[n]) and full[n] > 0])
        held = np.mean([r["heldout_rms"] for r in rs], axis=0)
        out["programmes"][name] = {
            "tests": rs[0]["tests"],
            "error_ratio_median": float(np.median(ratio)) if ratio.size else None,
            "error_ratio_p90": float(np.percentile(ratio, 90)) if ratio.size else None,
            "identifiable_fraction": identifiable(rs),
            "coverage_2se": coverage(rs),
            "heldout_rms": held.tolist(),
            "heldout_ratio": (held / held_full).tolist(),
            "fit_seconds_median": float(np.median([r["fit_seconds"] for r in rs])),
        }
    rand = [v for k, v in out["programmes"].items() if k.startswith("random-")]
    if rand:
        med = float(np.median([v["error_ratio_median"] for v in rand]))
        out["random_median_error_ratio"] = med
        out["plan_better_than_random_by"] = 1.0 - out["programmes"]["plan"]["error_ratio_median"] / med
    return json.loads(json.dumps(out))
