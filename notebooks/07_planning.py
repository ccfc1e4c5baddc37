# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Captive-test planning: a third of the tests for nearly the same knowledge
#
# The paper's model has a few hundred table values; its authors needed more than 400 captive tests per
# water depth to fit them. Here the model's own Fisher information at the KCS defaults chooses a third
# of the paper programme (139 of 418 tests): the predicted standard error of every coefficient against
# the full programme's, against random programmes of the same size and a stratified "paper-like" one,
# the certificate of how near the optimum the plan is, and then the check that no one can fake:
# campaigns simulated from hidden truths (the prior perturbed by 15 % plus three effects of the library),
# fitted as a user would, and the actual errors compared with the truth.
#
# The test suite runs this notebook at a small size (the 30-test programme, a budget of 10, one hidden
# truth, the graduated fit schedule); `docs/validation.md` has the paper-size numbers.

# %%
# %matplotlib inline
import os
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import rudderjax as rj
from rudderjax.app import plan_report
from rudderjax.app import plan_verification as verify

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"  # the test suite sets it
ship = rj.load_ship("kcs")
pool, budget = ("small", 10) if SMALL else ("paper", 139)

# %% [markdown]
# ## The plan
#
# Greedy selection by the V criterion (the mean predicted variance of the forces over every candidate
# test, the default) with exact block updates, then exchange passes; the noise is 2 % of each
# component's rms over the paper programme, in newtons, the same for every programme compared.

# %%
result = rj.planning.plan_tests(
    ship, budget, pool=pool, reference="pool" if SMALL else "paper", random_programmes=5 if SMALL else 20, progress=print
)
report = result.report[1.0]
plan = report["plan"]
print(f"\n{report['tests']} tests: {report['per_test_type']}")
print(
    f"SE / full programme's: median {plan['se_ratio_median']:.3f}, p90 {plan['se_ratio_p90']:.3f}, "
    f"{plan['identifiable']} of {plan['reference_identifiable']} values still identifiable"
)
cert = report["certificate"]
print(
    f"random programmes (median): {report['random']['median_of_medians']:.3f}; stratified: "
    f"{report['stratified']['se_ratio_median']:.3f}; certificate efficiency {cert['efficiency']:.3f}"
)
for t in result.tests[1.0][:8]:
    print("  ", t.test_type, t.parameters())

# %% [markdown]
# ## Standard errors against the number of tests
#
# Along the greedy order: the median and p90 of the ratio to the full programme's standard errors.

# %%
fig = plan_report.se_ratio_figure(result)
fig

# %% [markdown]
# ## Verification by fits
#
# One hidden truth per seed; the full programme, the plan, random and stratified programmes simulated
# at the same noise and fitted (at the small size only the full programme and the plan).
# `rudderjax plan verify --seeds 20` runs this as tasks on Dask distributed.

# %%
with tempfile.TemporaryDirectory() as tmp:
    plan_file = Path(tmp) / "plan.csv"
    rj.planning.write_plan(plan_file, result.tests)
    schedule = "graduated" if SMALL else "growth"
    tasks = verify.verification_tasks(
        ship="kcs",
        plan=str(plan_file),
        ukc=1.0,
        seeds=1 if SMALL else 3,
        pool=pool,
        randoms=0 if SMALL else 2,
        schedule=schedule,
        stratified=not SMALL,
    )
    runs = []
    for spec in tasks:
        runs.append({**verify.run_task(spec), **spec})
        print(f"seed {spec['seed']} {spec['programme']}: {runs[-1]['tests']} tests, fit {runs[-1]['fit_seconds']:.0f} s")
info = result.information[1.0]
targets = [n for n, ok in zip(info.names, rj.planning.reference_identifiable(info)) if ok]
summary = verify.summarise(runs, targets)
for name, p in summary["programmes"].items():
    print(
        f"{name:>12}: {p['tests']:3d} tests, error / full's median {p['error_ratio_median']:.3f}, p90 "
        f"{p['error_ratio_p90']:.3f}, coverage {100 * p['coverage_2se']:.0f} %, held-out rms ratio "
        f"{np.round(p['heldout_ratio'], 3)}"
    )

# %% [markdown]
# ## The verification at full size: the stored run log
#
# `rudderjax plan verify --seeds 20 --randoms 5` of the default plan above (139 tests, criterion V) is
# hours of fits on a laptop; its run log is kept in the repository
# (`benchmarks/results/plan-verify-kcs-v139/`: one record per fit, and `targets.json`, the 164 values the
# full programme's information identifies). Here the same summary is computed from it, over the seeds
# finished (all 20), and the plan's median and p90 error ratio are followed as the seeds accumulate: the
# p90 of a ratio of errors needs many seeds to settle.

# %%
import gzip
import json

import matplotlib.pyplot as plt

stored = Path(rj.__file__).resolve().parents[1] / "benchmarks" / "results" / "plan-verify-kcs-v139"
with gzip.open(stored / "runs.jsonl.gz", "rt") as f:
    log = [json.loads(line) for line in f]
stored_targets = json.loads((stored / "targets.json").read_text())
per_seed = {}
for r in log:
    per_seed.setdefault(r["seed"], []).append(r)
complete = sorted(s for s, rs in per_seed.items() if len(rs) == len({r["programme"] for r in log}))
print(f"{len(log)} fits; seeds complete: {complete}")
full_size = verify.summarise([r for r in log if r["seed"] in complete], stored_targets)
for name, p in full_size["programmes"].items():
    print(
        f"{name:>12}: {p['tests']:3d} tests, error / full's median {p['error_ratio_median']:.3f}, p90 "
        f"{p['error_ratio_p90']:.3f}, identifiable {100 * p['identifiable_fraction']:.1f} %, coverage "
        f"{100 * p['coverage_2se']:.1f} %, held-out rms ratio {np.round(p['heldout_ratio'], 3)}"
    )
print(
    f"plan better than the random programmes' median ({full_size['random_median_error_ratio']:.3f}) by "
    f"{100 * full_size['plan_better_than_random_by']:.0f} %"
)

# %%
seeds_used = range(1, len(complete) + 1)
cumulative = [verify.summarise([r for r in log if r["seed"] in complete[:k]], stored_targets) for k in seeds_used]
fig, ax = plt.subplots(figsize=(6, 3.5))
plan_of = [c["programmes"]["plan"] for c in cumulative]
ax.plot(seeds_used, [p["error_ratio_median"] for p in plan_of], "o-", label="plan: median")
ax.plot(seeds_used, [p["error_ratio_p90"] for p in plan_of], "s-", label="plan: p90")
ax.plot(seeds_used, [c["random_median_error_ratio"] for c in cumulative], "^--", label="random programmes: median")
for level in (1.1, 1.5):
    ax.axhline(level, color="grey", lw=0.8, ls=":")
ax.set_xlabel("seeds (hidden truths)")
ax.set_ylabel("actual error / full programme's")
ax.set_title("plan verify, 139 of 418 tests, KCS ukc 1.0")
ax.legend(fontsize=8)
fig.tight_layout()
fig

# %% [markdown]
# ## With repeated runs: the stretch target
#
# `rudderjax plan --budget 139 --repeats` (criterion V) may run a test more than once; it predicts a median
# standard error below the full programme's (a subset never can: repeats can), and so does the same plan with
# `--max-runs 2`. Their verifications (`benchmarks/results/plan-verify-kcs-v139-repeats/` and
# `...-max2/`) ran with `--reuse` of the run log above: the full programme's fits of each seed are the same
# ones, so only each plan's own fits were run and are stored; a repeated run gets noise of its own.

# %%
variants = {"plan, repeats": "plan-verify-kcs-v139-repeats", "plan, max 2 runs": "plan-verify-kcs-v139-max2"}
logs = {}
for name, folder in variants.items():
    with gzip.open(stored.parent / folder / "runs.jsonl.gz", "rt") as f:
        logs[name] = [r for r in map(json.loads, f) if r["programme"] == "plan"]  # the plan's own fits
seeds_rep = sorted(set(complete).intersection(*({r["seed"] for r in v} for v in logs.values())))
both = [r for r in log if r["seed"] in seeds_rep and r["programme"] in ("full", "plan")]
both += [{**r, "programme": name} for name, v in logs.items() for r in v if r["seed"] in seeds_rep]
with_rep = verify.summarise(both, stored_targets)
print(f"seeds {seeds_rep}")
for name in ("plan", *variants):
    p = with_rep["programmes"][name]
    print(
        f"{name:>16}: {p['tests']:3d} runs, error / full's median {p['error_ratio_median']:.3f}, p90 "
        f"{p['error_ratio_p90']:.3f}, identifiable {100 * p['identifiable_fraction']:.1f} %, coverage "
        f"{100 * p['coverage_2se']:.1f} %, held-out rms ratio {np.round(p['heldout_ratio'], 3)}"
    )
