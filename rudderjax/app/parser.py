"""The command line's parser: every command's options, their defaults and help text (no work here;
the commands themselves are in :mod:`rudderjax.app.cli`)."""

from __future__ import annotations

import argparse

__all__ = ["build_parser"]

_TORQUE_HELP = "torque model: (2.9) c_P c F_Y, (5.3) with the drift, yaw and loading terms, (5.12) with c_P(alpha)"
_SHIP_HELP = "built-in ship (kcs, kcs-full) or a ship TOML file (docs/files.md, 'Ship file')"


def _forcemap_options(sub, fmt) -> None:
    from .arguments import number

    fm = sub.add_parser(
        "forcemap",
        formatter_class=fmt,
        help="four-quadrant force map over delta x eps* (beta = gamma = 0)",
        description="The four-quadrant map of F_X, F_Y, F_Q over the rudder angle delta and the loading angle eps* "
        "at beta = gamma = 0, written as forcemap.nc (or forcemap.zarr) and forcemap.png into --out.",
    )
    fm.add_argument("--ship", default="kcs", help=_SHIP_HELP)
    fm.add_argument("--coefficients", default=None, help="coefficient file (JSON) (default: the ship's)")
    fm.add_argument("--ukc", type=number(low=0, low_open=True), default=1.0, help="under-keel clearance, fraction of draft")
    fm.add_argument(
        "--torque-model",
        default=None,
        choices=["2.9", "5.3", "5.12", "combined"],
        help=_TORQUE_HELP + " (default: the coefficient file's, else 5.3)",
    )
    fm.add_argument("--delta-max", type=number(low=0, low_open=True, high=180), default=35.0, help="largest |delta| [deg]")
    fm.add_argument("--delta-step", type=number(low=0, low_open=True), default=1.0, help="delta step [deg]")
    fm.add_argument("--eps-step", type=number(low=0, low_open=True, high=180), default=2.0, help="eps* step [deg]")
    fm.add_argument("--null", nargs="+", default=[], metavar="NAME", help="coefficients set to their null value (torque.c_P_eps)")
    fm.add_argument(
        "--nondimensional",
        action="store_true",
        help="also write and draw C_X = F_X/(1/2 rho A_R V_ref^2), C_Y likewise, C_Q = F_Q/(1/2 rho A_R c V_ref^2)",
    )
    fm.add_argument("--format", default="netcdf", choices=["netcdf", "zarr"], help="map file: forcemap.nc or forcemap.zarr")
    fm.add_argument("--max-points", type=number(integer=True, low=1), default=10_000_000, help="refuse larger grids")
    fm.add_argument("--out", required=True, help="output folder (forcemap.nc, forcemap.png)")


def _sweep_options(sub, fmt) -> None:
    from .arguments import number

    sw = sub.add_parser(
        "sweep",
        formatter_class=fmt,
        help="run a sweep definition file (TOML, or Python with main(argv))",
        description="Run a sweep file (docs/files.md, 'Sweep file'; examples in sweeps/). An interrupted forcemap "
        "sweep keeps what it computed: set [run] resume = true and run the same command to continue.",
    )
    sw.add_argument("file", help="sweep file, e.g. sweeps/kcs_forcemap_4q.toml")
    sw.add_argument("--max-points", type=number(integer=True, low=1), default=100_000_000, help="refuse larger grids")
    sw.add_argument("--out", required=True, help="output folder")


def _steer_options(sub, fmt) -> None:
    st = sub.add_parser(
        "steer",
        formatter_class=fmt,
        help="steering cases: zigzag (Fig. 19a), oil-loss (Fig. 19b), imo, or a scenario TOML",
        description="Steering-gear cases of sec. 5.3.3 at ukc 100 %%: zigzag (Fig. 19a), oil-loss (Fig. 19b), imo (the "
        "35 -> 30 deg check), or a scenario file.",
        epilog="Scenario files: docs/files.md, 'Steering scenario file' (sections [gear], [motion], [order], "
        "[failure], [run]); the keys written to result.json: docs/guides/steering.md.",
    )
    st.add_argument("--ship", default="kcs-full", help=_SHIP_HELP)
    st.add_argument("--case", required=True, help="zigzag | oil-loss | imo | path to a scenario .toml")
    st.add_argument("--out", required=True, help="output folder (result.json, CSV, PNG)")


def _campaign_options(sub, fmt) -> None:
    from .arguments import number

    ca = sub.add_parser(
        "campaign",
        formatter_class=fmt,
        help="generate a synthetic captive-test campaign (CSV) from known coefficients",
        description="A synthetic captive-test campaign (docs/files.md, 'Campaign file') from known coefficients, "
        "with seeded measurement noise.",
    )
    ca.add_argument("--ship", default="kcs", help=_SHIP_HELP)
    ca.add_argument("--out", required=True, help="campaign CSV to write (an existing file only with --force)")
    ca.add_argument("--force", action="store_true", help="replace an existing --out file")
    ca.add_argument("--truth", default=None, help="coefficient file used as the truth (default: the ship's)")
    ca.add_argument(
        "--size",
        default="paper",
        choices=["paper", "small", "dense"],
        help="paper: 418 tests per ukc; small: 30; dense: about 2,000",
    )
    ca.add_argument("--plan", default=None, help="run the tests of a plan file (rudderjax plan) instead of --size")
    ca.add_argument(
        "--noise-newtons",
        type=number(low=0),
        nargs=4,
        default=None,
        metavar=("F_X", "F_Y", "F_Q", "T_P"),
        help="noise sd of F_X, F_Y [N], F_Q [N m], T_P [N] instead of --noise (the same for any tests)",
    )
    ca.add_argument(
        "--ukc",
        type=number(low=0, low_open=True),
        nargs="+",
        default=[1.0, 0.5, 0.2, 0.1],
        help="under-keel clearances to generate, fractions of draft",
    )
    ca.add_argument("--noise", type=number(low=0), default=0.02, help="noise sd as a fraction of each component's rms")
    ca.add_argument("--seed", type=number(integer=True, low=0), default=0, help="seed of the noise and of the oscillation phases")
    ca.add_argument(
        "--q4-oscillation",
        type=number(low=0),
        default=0.0,
        help="Fig. 11 lateral-force oscillation amplitude, fraction of 1/2 rho A_R (0.7 pi n D_P)^2",
    )
    ca.add_argument("--null", nargs="*", default=[], metavar="NAME", help="coefficients set to their null value (lateral.uplift)")
    ca.add_argument(
        "--effect",
        action="append",
        default=[],
        metavar="NAME[=AMPLITUDE]",
        help="add an effect of the library to the truth (after --null), at AMPLITUDE times its nominal shape "
        "(default 1); repeatable (docs/guides/discovery.md)",
    )
    ca.add_argument(
        "--effect-seed",
        type=number(integer=True, low=0),
        default=None,
        help="random shapes of the nominal size for the effects (seed; default: the nominal shapes)",
    )
    ca.add_argument(
        "--torque-model",
        default="5.3",
        choices=["2.9", "5.3", "5.12", "combined"],
        help="torque model of the campaign's F_Q; a truth torque table it does not read is an error",
    )


def _fit_options(sub, fmt) -> None:
    from .arguments import number

    fi = sub.add_parser(
        "fit", formatter_class=fmt, help="calibrate the coefficients against a captive-test campaign (CSV or Parquet)"
    )
    fi.add_argument("campaign", help="campaign file (docs/files.md, 'Campaign file'); builtin:examples/... for the examples")
    fi.add_argument("--ship", default="kcs", help="built-in ship (kcs, kcs-full, kvlcc2-hmri) or a ship TOML")
    fi.add_argument("--out", required=True, help="output folder (coefficients.json, report.json, report.md, PNG)")
    fi.add_argument("--ukc", type=number(low=0, low_open=True), nargs="*", default=None, help="ukc values to fit (default: all)")
    fi.add_argument(
        "--start",
        default=None,
        help="full-table schedules: start 'ship' (its coefficients; the default), 'null' or a coefficient file",
    )
    fi.add_argument("--no-second-start", action="store_true", help="full-table schedules: skip the second start")
    fi.add_argument(
        "--schedule",
        default="growth",
        choices=["growth", "graduated", "paper", "joint"],
        help="growth: the plain model grown by cross-validated effects; graduated, paper, joint: every table value",
    )
    fi.add_argument("--knot-step", type=number(low=0, low_open=True, high=180), default=15.0, help="table knot spacing [deg]")
    fi.add_argument("--smoothness", type=number(low=0), default=0.01, help="weight of the second-difference penalty")
    fi.add_argument(
        "--huber", type=number(low=0, low_open=True), default=None, help="Huber threshold on normalised residuals (default: none)"
    )
    fi.add_argument(
        "--heldout", type=number(low=0, high=1, high_open=True), default=0.2, help="fraction of tests held out (0: none)"
    )
    fi.add_argument("--seed", type=number(integer=True, low=0), default=0, help="seed of the held-out split")
    fi.add_argument(
        "--torque-model",
        default="auto",
        choices=["auto", "2.9", "5.3", "5.12", "combined"],
        help="torque model of F_Q (auto: the growth chooses the (5.3) and (5.12) terms by cross-validation; "
        "the full-table schedules fit (5.3))",
    )
    fi.add_argument(
        "--term",
        action="append",
        default=[],
        metavar="TERM",
        help="growth: a written term the growth may add beside the library's effects, e.g. "
        "'F_X += drag x sign delta' (docs/guides/discovery.md); repeatable",
    )


def _predict_options(sub, fmt) -> None:
    pr = sub.add_parser(
        "predict", formatter_class=fmt, help="the model's forces at every sample of a campaign, against the measured ones"
    )
    pr.add_argument("campaign", help="campaign file (format: docs/files.md, 'Campaign file')")
    pr.add_argument("--ship", default="kcs", help="built-in ship or a ship TOML")
    pr.add_argument("--coefficients", default=None, help="coefficient file (e.g. a fit's coefficients.json); default: the ship's")
    pr.add_argument("--out", required=True, help="output folder (prediction.csv, report.json)")
    pr.add_argument(
        "--torque-model",
        default=None,
        choices=["2.9", "5.3", "5.12", "combined"],
        help="torque model of F_Q (default: the coefficient file's, else 5.3)",
    )


def _discover_options(sub, fmt) -> None:
    di = sub.add_parser(
        "discover", formatter_class=fmt, help="find the effects the model misses in a campaign (score tests, refits, report)"
    )
    di.add_argument("campaign", help="campaign file")
    di.add_argument("--ship", default="kcs", help="built-in ship or ship TOML")
    di.add_argument("--base", nargs="*", default=[], help="effects already in the base model (default: the plain model)")
    di.add_argument("--ukc", type=float, default=None, help="ukc to study (default: the largest in the campaign)")
    di.add_argument("--heldout", type=float, default=0.2, help="fraction of tests held out (by test_id)")
    di.add_argument("--seed", type=int, default=0, help="seed of the held-out split")
    di.add_argument(
        "--min-z",
        type=float,
        default=1.0,
        dest="min_z",
        help="signed-rank score over the tests an addition's cross-validated gain must reach "
        "(default 1: the one-standard-error rule)",
    )
    di.add_argument("--out", required=True, help="output folder (report.json, report.md, residual_maps.png)")


def _manoeuvre_options(sub, fmt) -> None:
    from .arguments import number

    ma = sub.add_parser(
        "manoeuvre",
        formatter_class=fmt,
        help="3-DOF MMG manoeuvres: zigzag, turning circle, crash stop, replay",
        description="A manoeuvre of the 3-DOF MMG model (Yasukawa & Yoshimura 2015) with this package's four-quadrant "
        "rudder (or the MMG rudder) and the steering in the loop, from a steady approach.",
        epilog="The model, the ships and the keys of result.json: docs/guides/manoeuvring.md. Rudder angles in files are "
        "this package's (> 0 trailing edge to port; a starboard rudder is negative).",
    )
    ma.add_argument(
        "--ship", default="kvlcc2", help="kvlcc2, kvlcc2-model, kcs-full, kcs, or an MMG ship TOML (PATH or PATH#NAME)"
    )
    ma.add_argument("--case", required=True, choices=["zigzag", "turning", "stop", "replay"], help="the manoeuvre")
    ma.add_argument(
        "--angle",
        type=number(low=0, low_open=True, high=90),
        default=None,
        help="rudder angle [deg] (default 10 for zigzag, 35 for turning)",
    )
    ma.add_argument(
        "--check", type=number(low=0, low_open=True, high=90), default=None, help="zigzag heading check [deg] (default: --angle)"
    )
    ma.add_argument("--first", choices=["port", "starboard"], default="starboard", help="side of the first rudder order")
    ma.add_argument("--input", default=None, help="replay: CSV with columns t, delta_deg, n (optional psi_deg)")
    ma.add_argument("--speed", type=number(low=0, low_open=True), default=None, help="approach speed [m/s] (default: the ship's)")
    ma.add_argument(
        "--n", type=number(low=0, low_open=True), default=None, help="propeller rate [1/s] (default: solved for the approach)"
    )
    ma.add_argument(
        "--rudder", choices=["four-quadrant", "mmg", "both"], default="four-quadrant", help="rudder model ('both': compare)"
    )
    ma.add_argument("--propeller", choices=["four-quadrant", "mmg"], default="four-quadrant", help="thrust model")
    ma.add_argument(
        "--steering",
        choices=["servo", "gear", "prescribed"],
        default=None,
        help="rudder motion: rate-limited servo, the steering gear (5.7), or the order as it is "
        "(default: servo; replay: prescribed)",
    )
    ma.add_argument(
        "--gear-torque",
        type=number(low=0, low_open=True),
        default=None,
        help="steering gear Q_SG,max [kNm] (with --steering gear)",
    )
    ma.add_argument(
        "--x-form", choices=["difference", "direct"], default="difference", help="rudder X: F_X(delta) - F_X(0), or F_X(delta)"
    )
    ma.add_argument("--duration", type=number(low=0, low_open=True), default=None, help="simulated time [s] (default per case)")
    ma.add_argument("--dt", type=number(low=0, low_open=True), default=None, help="time step [s] (default L_pp / U0 / 100)")
    ma.add_argument("--out", required=True, help="output folder (result.json, timeseries.csv, PNG)")


def _plan_options(sub, fmt) -> None:
    from .arguments import number

    pl = sub.add_parser(
        "plan",
        formatter_class=fmt,
        help="plan a captive-test programme by the model's Fisher information",
        description="Choose --budget tests per ukc from a pool of candidate tests (the paper's test families) that "
        "minimise the model's predicted uncertainty at a prior set (--criterion; default V, the mean predicted force "
        "variance over the pool); writes plan.csv, "
        "report.json, report.md and se_ratio.png into --out. 'rudderjax plan verify' checks a plan by simulated "
        "campaigns and fits (docs/guides/planning.md).",
    )
    pl.add_argument("action", nargs="?", choices=["verify"], help="verify: Monte-Carlo check of the plan in --plan by fits")
    pl.add_argument("--ship", default="kcs", help=_SHIP_HELP)
    pl.add_argument("--prior", default=None, help="coefficient file (JSON) the information is computed at (default: the ship's)")
    pl.add_argument(
        "--budget",
        type=number(low=0, low_open=True),
        default=None,
        help="tests per ukc (the total cost with --cost); required to plan",
    )
    pl.add_argument(
        "--criterion",
        default="V",
        choices=["V", "A-rel", "D", "Ds"],
        help="A-rel: mean relative variance of the identifiable values; V: mean prediction variance over the "
        "pool; D: log det; Ds: log det on --targets",
    )
    pl.add_argument("--targets", nargs="+", default=[], metavar="COEFFICIENT", help="coefficients of Ds (lateral.K_m, *.zeta)")
    pl.add_argument("--pool", default="paper", choices=["paper", "dense", "small"], help="candidates: 418, ~2000 or 30 tests")
    pl.add_argument("--reference", default="paper", choices=["paper", "pool"], help="the full programme compared with")
    pl.add_argument("--repeats", action="store_true", help="allow a test to be run more than once")
    pl.add_argument(
        "--max-runs",
        type=number(integer=True, low=1),
        default=None,
        metavar="N",
        help="with --repeats, run no test more than N times (default: no limit)",
    )
    pl.add_argument("--ukc", type=number(low=0, low_open=True), nargs="+", default=[1.0], help="under-keel clearances to plan")
    pl.add_argument(
        "--cost", action="append", default=[], metavar="TYPE=COST", help="cost of a test type relative to 1 (yaw=2); repeatable"
    )
    pl.add_argument("--robust", type=number(integer=True, low=0), default=0, help="average the criterion over N prior draws")
    pl.add_argument(
        "--noise-newtons",
        type=number(low=0, low_open=True),
        nargs=3,
        default=None,
        metavar=("F_X", "F_Y", "F_Q"),
        help="noise sd of F_X, F_Y [N] and F_Q [N m] (default: 2 %% of the rms, paper programme)",
    )
    pl.add_argument("--exchange-passes", type=number(integer=True, low=0), default=2, help="most exchange passes (0: greedy)")
    pl.add_argument("--random", type=number(integer=True, low=0), default=20, help="random programmes to compare with")
    pl.add_argument("--seed", type=number(integer=True, low=0), default=0, help="seed of the random programmes and prior draws")
    pl.add_argument("--torque-model", default="5.3", choices=["2.9", "5.3", "5.12", "combined"], help=_TORQUE_HELP)
    pl.add_argument("--plan", default=None, help="verify: the plan.csv to check")
    pl.add_argument("--seeds", type=number(integer=True, low=1), default=20, help="verify: noise seeds (hidden truths)")
    pl.add_argument("--randoms", type=number(integer=True, low=0), default=5, help="verify: random programmes per seed")
    pl.add_argument(
        "--workers",
        type=number(integer=True, low=0),
        default=None,
        help="verify: Dask LocalCluster workers (default: one per core; 0: in this process)",
    )
    pl.add_argument("--scheduler", default=None, help="verify: address of an existing Dask scheduler (tcp://host:8786)")
    pl.add_argument(
        "--reuse",
        default=None,
        metavar="DIR",
        help="verify: take the fits that do not depend on the plan (the full programme's; the random and "
        "stratified programmes' of the same size) from another verification's --out",
    )
    pl.add_argument("--out", required=True, help="output folder")


def build_parser(description: str) -> argparse.ArgumentParser:
    """The ``rudderjax`` parser: one sub-command per command, each with its options and help."""
    from .arguments import ArgumentParser, HelpFormatter

    parser = ArgumentParser(prog="rudderjax", description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    fmt = HelpFormatter
    for options in (
        _forcemap_options,
        _sweep_options,
        _steer_options,
        _campaign_options,
        _fit_options,
        _predict_options,
        _discover_options,
        _manoeuvre_options,
        _plan_options,
    ):
        options(sub, fmt)
    return parser
