"""Cells of notebooks/04_discovery (written by scripts/make_notebooks.py)."""

DISCOVERY = [
    (
        "md",
        """# Discrepancy workflow: find the effect the model misses

The paper went from a first-quadrant model to the final one by seeing where it failed; in quadrant
4 the wake came out absurd until the vortex-ring uplift was added (sec. 4.4). Here the uplift is
hidden in a synthetic campaign (the plain model plus the uplift, 2 % noise), and the workflow starts
from the plain model: it fits it, localises the disagreement, ranks every effect of the library by a
score test, confirms the best by a refit, and shows the residual maps before and after.""",
    ),
    (
        "code",
        """import os
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import matplotlib
matplotlib.use("Agg")
import rudderjax as rj
from rudderjax.discovery import discover, plain_coefficients, write_discovery_report
from rudderjax.effects import EFFECTS, with_effect
from rudderjax.synthetic import generate_campaign

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"
ship = rj.load_ship("kcs")
truth = with_effect(plain_coefficients(ship), "vortex_ring_uplift", 3.0)
print("uplift knots [deg]:", truth.lateral.uplift.knots_deg(), "values:", np.asarray(truth.lateral.uplift.values))
campaign = generate_campaign(ship, rj.CoefficientsByUKC(ukc=(1.0,), sets=(truth,)), size="small" if SMALL else "paper",
                             noise=0.02, seed=1, ukc=(1.0,), torque_model="combined")
print(len(campaign), "samples; the library:", ", ".join(EFFECTS))""",
    ),
    ("md", "## Run the workflow from the plain model"),
    (
        "code",
        """report = discover(ship, campaign, progress=print)
print("\\nwhere the plain model disagrees (share of each component's residual sum of squares):")
for x in report["localisation_base"][:6]:
    print(f"  {x['component']}, {x['bin']}: {x['share']:.0%} (mean square {x['mean_square']:.3g})")
for s in report["steps"]:
    print(f"\\nnamed: {s['effect']} -- {s['where']}")
    print(f"  score statistic {s['statistic']:.1f} on {s['df']} df, held-out gap {s['gap_before']:.4f} -> {s['gap_after']:.4f}")
print("\\nfinal model: plain +", report["final"], "; unexplained:", report["unexplained"] or "nothing")""",
    ),
    ("md", "## Residual maps before and after (rms residual / sd over eps* x delta, per component)"),
    (
        "code",
        """files = write_discovery_report(report, ship, "discovery_report")
import shutil
shutil.copy("discovery_report/residual_maps.png", "discovery_residual_maps.png")
print("\\n".join(str(f) for f in files))
print(open("discovery_report/report.md").read()[:1200])""",
    ),
]
