"""Cells of notebooks/03_calibration (written by scripts/make_notebooks.py)."""

CALIBRATION = [
    (
        "md",
        """# Calibration against a captive-test campaign

Generate a synthetic campaign from known coefficients (the KCS defaults) with 2 % measurement noise,
fit every coefficient table from the plain model (constant K_m, zeta, one k_H, no uplift, no torque
terms), print the paper's Table 2/3 statistics (regression of modelled on measured) on the fitting
and on the held-out tests, and compare the fitted tables with the truth, with their standard-error bands.""",
    ),
    (
        "code",
        """import os
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import rudderjax as rj
from rudderjax.synthetic import generate_campaign
from rudderjax.calibration import fit_campaign, relayout
from rudderjax.app.fit_report import write_fit_report
from rudderjax.sensitivity import parameters

SMALL = os.environ.get("RUDDERJAX_NOTEBOOK_SMALL") == "1"
ship = rj.load_ship("kcs")
campaign = generate_campaign(ship, size="small" if SMALL else "paper", noise=0.02, seed=1, ukc=(1.0,) if SMALL else (1.0, 0.2))
print(len(campaign), "samples in", len(set(campaign.test_id.tolist())), "tests;", sorted(set(campaign.test_type.tolist())))""",
    ),
    ("md", "## Fit from the plain model (held-out split by test, 20 %)"),
    (
        "code",
        """fit = fit_campaign(ship, campaign, start="null", progress=print)
for split, stats in (("fitting samples", fit.stats_fit), ("held-out tests", fit.stats_heldout)):
    print(f"\\n{split}:  component  slope   intercept    R^2      rmse")
    for k, s in stats.items():
        print(f"{'':16s} {k}    {s['slope']:.4f}  {s['intercept']:+.2e}  {s['r2']:.5f}  {s['rmse']:.3g}")
for u, r in fit.per_ukc.items():
    print(f"ukc {u}: starts {[(s['start'], round(s['loss'], 5)) for s in r.starts]}, same loss: {r.same_loss}; "
          f"{int(r.identifiable.sum())} of {len(r.names)} values identifiable; w_T from {r.wake['source']}")""",
    ),
    ("md", "## Fitted tables against the truth (+-2 standard errors where identifiable)"),
    (
        "code",
        """r = fit.per_ukc[1.0]
truth = np.asarray(parameters(relayout(r.coefficients, ship.coefficients[1.0]))[0])
fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
for ax, g in zip(axes.ravel(), ["lateral.K_m", "lateral.k_Hv", "lateral.zeta", "lateral.uplift", "w_T", "torque.c_P_eps"]):
    sel = np.array([n.split("@")[0] == g for n in r.names])
    k = np.array([float(n.split("@")[1][:-3]) for n in np.array(r.names)[sel]])
    th, se, ok = r.theta[sel], r.stderr[sel], r.identifiable[sel]
    ax.fill_between(k, th - 2 * se, th + 2 * se, where=ok, alpha=0.3, label="fit +-2 SE")
    ax.plot(k, th, "o-", ms=3, label="fitted")
    ax.plot(k, truth[sel], "k--", label="truth")
    ax.set_title(g); ax.set_xlim(-180, 180)
axes[0, 0].legend(fontsize=8)
fig.tight_layout(); fig.savefig("calibration_tables.png", dpi=100)
z = (r.theta - truth) / r.stderr
print("identifiable values within 2 SE of the truth:", f"{np.mean(np.abs(z[r.identifiable]) < 2):.0%}",
      "; largest |error| / SE:", f"{np.max(np.abs(z[r.identifiable])):.2f}")""",
    ),
    ("md", "## The report a fit writes (coefficients.json is accepted by `rudderjax forcemap --coefficients`)"),
    (
        "code",
        """files = write_fit_report(fit, campaign, ship, "calibration_report", truth=ship.coefficients)
print("\\n".join(str(f) for f in files))
print(open("calibration_report/report.md").read()[:1500])""",
    ),
]
