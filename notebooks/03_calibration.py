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
# # Calibration against a captive-test campaign
#
# Generate a synthetic campaign from known coefficients (the KCS defaults) with 2 % measurement noise,
# fit every coefficient table from the plain model (constant K_m, zeta, one k_H, no uplift, no torque
# terms), print the paper's Table 2/3 statistics (regression of modelled on measured) on the fitting
# and on the held-out tests, and compare the fitted tables with the truth, with their standard-error
# bands.
#
# With your own measurements, load them with `rj.load_campaign("tests.csv")` (the columns are in
# `docs/files.md`) instead of generating them; the command line does the same with `rudderjax fit`
# (`docs/guides/calibration.md`).

# %%
# %matplotlib inline
import os
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import rudderjax as rj
from rudderjax.app import fit_report

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"  # a small campaign at one ukc (the test suite sets it)
ship = rj.load_ship("kcs")
campaign = rj.generate_campaign(ship, size="small" if SMALL else "paper", noise=0.02, seed=1, ukc=(1.0,) if SMALL else (1.0, 0.2))
print(len(campaign), "samples in", len(set(campaign.test_id.tolist())), "tests;", sorted(set(campaign.test_type.tolist())))

# %% [markdown]
# ## Fit from the plain model (held-out split by test, 20 %)
#
# One coefficient set per under-keel clearance. Whole tests (not single samples) are held out, so the
# held-out statistics say how the model predicts a test it has not seen. Each fit is started twice
# (here from the plain model and from the ship's own set); the same final loss from both says the
# optimiser did not stop in a local minimum. This notebook fits every table value (the "graduated"
# schedule: the campaign is large and clean); the default schedule, "growth", starts from the plain
# model and adds only the effects that cross-validation supports, the choice for a small real campaign
# (docs/guides/calibration.md).

# %%
fit = rj.fit_campaign(ship, campaign, schedule=rj.calibration.Staged("graduated", start="null"), progress=print)
for split, stats in (("fitting samples", fit.stats_fit), ("held-out tests", fit.stats_heldout)):
    print(f"\n{split}:  component  1-SSE/SST  nrms    rmse    (trend line: slope  intercept  R^2)")
    for k, s in stats.items():
        print(
            f"{'':16s} {k}    {s['cod']:.5f}  {s['nrmse']:.4f}  {s['rmse']:.3g}"
            f"    ({s['slope']:.4f}  {s['intercept']:+.2e}  {s['trend_r2']:.5f})"
        )
for u, r in fit.per_ukc.items():
    print(
        f"ukc {u}: starts {[(s['start'], round(s['loss'], 5)) for s in r.starts]}, same loss: {r.same_loss}; "
        f"{int(r.identifiable.sum())} of {len(r.names)} values identifiable; w_T from {r.wake['source']}"
    )

# %% [markdown]
# ## Modelled against measured
#
# Grey: the fitting samples; red: the held-out tests. On the diagonal the model reproduces the tank.

# %%
fit_report.fit_scatter(fit, campaign)

# %% [markdown]
# ## Fitted tables against the truth
#
# Each table is fitted at knots every 15 deg (plus its own knots); the band is +-2 standard errors where a
# value is identifiable, a cross marks a value the campaign does not determine (`fit.per_ukc[1.0].reasons`
# says why, per value).

# %%
fit_report.fit_tables(fit, truth=ship.coefficients)

# %% [markdown]
# How far each fitted table lies from the truth, in standard errors (over the identifiable values):
# with a correct model and honest standard errors about 95 % lie within 2.

# %%
r = fit.per_ukc[1.0]
truth = np.asarray(rj.parameters.parameters(rj.parameters.relayout(r.coefficients, ship.coefficients[1.0]))[0])
z = (r.theta - truth) / r.stderr
print(f"{'coefficient':22s} {'values':>6s} {'identifiable':>12s} {'max |error|/SE':>15s}")
for name in r.index.groups:
    sel = r.index(name)
    ok = r.identifiable[sel]
    worst = f"{np.max(np.abs(z[sel][ok])):15.2f}" if ok.any() else f"{'-':>15s}"
    print(f"{name:22s} {sel.size:6d} {int(ok.sum()):12d} {worst}")
print(
    "identifiable values within 2 SE of the truth:",
    f"{np.mean(np.abs(z[r.identifiable]) < 2):.0%}",
    "; largest |error| / SE:",
    f"{np.max(np.abs(z[r.identifiable])):.2f}",
)

# %% [markdown]
# ## Residuals against eps*, delta and beta
#
# A pattern here (a trend over eps*, a step at a quadrant boundary) is what the model misses; notebook
# 04 turns this look into a test.

# %%
fit_report.fit_residuals(fit, campaign, ship)

# %% [markdown]
# ## The report a fit writes
#
# `coefficients.json` is accepted by `rudderjax forcemap --coefficients` and by `rj.load_coefficients`.
# Here it goes to a temporary folder; in your own work give a folder of your choice.

# %%
with tempfile.TemporaryDirectory() as tmp:
    files = fit_report.write_fit_report(fit, campaign, ship, Path(tmp) / "calibration_report", truth=ship.coefficients)
    print("\n".join(f.name for f in files))
    print((Path(tmp) / "calibration_report" / "report.md").read_text()[:1500])
