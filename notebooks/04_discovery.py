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
# # Discrepancy workflow: find the effect the model misses
#
# The paper went from a first-quadrant model to the final one by seeing where it failed; in quadrant
# 4 the wake came out absurd until the vortex-ring uplift was added (sec. 4.4). Here the uplift is
# hidden in a synthetic campaign (the plain model plus the uplift, 2 % noise), and the workflow starts
# from the plain model: it fits it, localises the disagreement, ranks every effect of the library by a
# score test, cross-validates the leading ones, and shows the residual maps before and after.
#
# On your own campaign (`rj.load_campaign`), the same call says which of the library's effects the
# measurements ask for, and where in the four quadrants; `rudderjax discover` does it from the command
# line (`docs/guides/discovery.md`).

# %%
# %matplotlib inline
import os
import tempfile
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import rudderjax as rj
from rudderjax.app import discovery_report

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"  # a small campaign (the test suite sets it)
ship = rj.load_ship("kcs")
truth = rj.with_effect(rj.plain_coefficients(ship), "vortex_ring_uplift", 3.0)
print("uplift knots [deg]:", truth.lateral.uplift.knots_deg(), "values:", np.asarray(truth.lateral.uplift.values))
campaign = rj.generate_campaign(
    ship,
    rj.CoefficientsByUKC(ukc=(1.0,), sets=(truth,)),
    size="small" if SMALL else "paper",
    noise=0.02,
    seed=1,
    ukc=(1.0,),
    torque_model="combined",
)
print(len(campaign), "samples; the library:", ", ".join(rj.EFFECTS))

# %% [markdown]
# ## Run the workflow from the plain model
#
# The held-out gap is the pooled rms of (modelled - measured) / sd over the held-out tests; an effect is
# named only when it lowers the cross-validated error consistently over the tests and closes a clear
# part of that gap.

# %%
report = rj.discover(ship, campaign, progress=print)
print("\nwhere the plain model disagrees (share of each component's residual sum of squares):")
for x in report.localisation_base[:6]:
    print(f"  {x['component']}, {x['bin']}: {x['share']:.0%} (mean square {x['mean_square']:.3g})")
for s in report.steps:
    print(f"\nnamed: {s.effect} -- {s.where}")
    print(f"  score statistic {s.statistic:.1f} on {s.df} df, held-out gap {s.gap_before:.4f} -> {s.gap_after:.4f}")
print("\nfinal model: plain +", report.final, "; unexplained:", report.unexplained or "nothing")

# %% [markdown]
# ## Residual maps before and after
#
# The rms of the normalised residual (modelled - measured) / sd over eps* x delta, per component, after
# each step: the quadrant-4 patch of the plain model goes once the uplift is in.

# %%
discovery_report.residual_maps(report, ship)

# %% [markdown]
# ## The report the workflow writes
#
# `report.json`, `report.md` and the residual maps; here in a temporary folder.

# %%
with tempfile.TemporaryDirectory() as tmp:
    files = discovery_report.write_discovery_report(report, ship, Path(tmp) / "discovery_report")
    print("\n".join(f.name for f in files))
    print((Path(tmp) / "discovery_report" / "report.md").read_text()[:1200])
