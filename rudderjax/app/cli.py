"""Command line: ``rudderjax forcemap | sweep | steer | campaign | fit | discover`` (each ``--out DIR``)."""

from __future__ import annotations

import argparse
import sys

from ..io import InputError

__all__ = ["main"]


def _forcemap(args) -> int:
    import numpy as np

    from ..coefficients import load_coefficients
    from ..ship import load_ship
    from .forcemap_job import run_forcemap

    ship = load_ship(args.ship)
    coefficients = load_coefficients(args.coefficients) if args.coefficients else None
    delta = np.arange(-args.delta_max, args.delta_max + 1e-9, args.delta_step)
    eps = np.arange(-180.0, 180.0 + 1e-9, args.eps_step)
    run_forcemap(ship, coefficients, delta=delta, eps_star=eps, ukc=args.ukc, torque_model=args.torque_model, out_dir=args.out)
    return 0


def _sweep(args) -> int:
    from .sweepfile import run_sweep_file

    files = run_sweep_file(args.file, args.out)
    for f in files:
        print(f"wrote {f}")
    return 0


def _steer(args) -> int:
    import json

    from .steering_cases import steer_case

    result = steer_case(args.case, args.ship, args.out)
    print(json.dumps(result, indent=1)[:4000])
    from pathlib import Path

    for f in sorted(Path(args.out).iterdir()):
        print(f"wrote {f}")
    return 0


def _campaign(args) -> int:
    from ..campaign import write_campaign
    from ..coefficients import load_coefficients
    from ..ship import load_ship
    from ..synthetic import generate_campaign

    ship = load_ship(args.ship)
    truth = load_coefficients(args.truth) if args.truth else None
    c = generate_campaign(
        ship, truth, ukc=tuple(args.ukc), size=args.size, noise=args.noise, seed=args.seed,
        q4_oscillation=args.q4_oscillation, null=tuple(args.null),
    )  # fmt: skip
    path = write_campaign(args.out, c)
    tests = len(set(c.test_id.tolist()))
    print(f"wrote {path}: {len(c)} samples in {tests} tests, ukc {args.ukc}, noise {args.noise:g} of each rms, seed {args.seed}")
    return 0


def _fit(args) -> int:
    from ..calibration import SCHEDULES, fit_campaign
    from ..campaign import load_campaign
    from ..coefficients import load_coefficients
    from ..ship import load_ship
    from .fit_report import write_fit_report

    ship = load_ship(args.ship)
    campaign = load_campaign(args.campaign)
    start = {"null": "null", "ship": None}.get(args.start) if args.start in ("null", "ship") else load_coefficients(args.start)
    if args.schedule not in SCHEDULES:
        raise InputError(f"--schedule must be one of {list(SCHEDULES)}")
    levels = sorted({float(u) for u in campaign.ukc}, reverse=True) if not args.ukc else args.ukc
    tests = len(set(campaign.test_id.tolist()))
    print(f"rudderjax fit: {campaign.source}: {len(campaign)} samples in {tests} tests, ukc {levels}; ship {ship.name}")
    fit = fit_campaign(
        ship, campaign, ukc=levels, heldout_fraction=args.heldout, seed=args.seed, progress=lambda m: print("  " + m, flush=True),
        start=start, knot_step_deg=args.knot_step, smoothness=args.smoothness, huber=args.huber,
        torque_model=args.torque_model, schedule=args.schedule, second_start=not args.no_second_start,
    )  # fmt: skip
    for f in write_fit_report(fit, campaign, ship, args.out):
        print(f"wrote {f}")
    for split, stats in (("fit", fit.stats_fit), ("held out", fit.stats_heldout)):
        print(f"  {split}: " + ", ".join(f"{k} R2 {s['r2']:.5f} slope {s['slope']:.4f}" for k, s in stats.items()))
    bad = [u for u, r in fit.per_ukc.items() if not r.same_loss]
    if bad:
        print(f"  note: at ukc {bad} the two starts did not reach the same loss (a local minimum); the lower is kept")
    return 0


def _discover(args) -> int:
    from ..campaign import load_campaign
    from ..discovery import discover
    from ..ship import load_ship
    from .discovery_report import write_discovery_report

    ship = load_ship(args.ship)
    campaign = load_campaign(args.campaign)
    print(
        f"rudderjax discover: {campaign.source}: {len(campaign)} samples; ship {ship.name}; "
        f"base: plain + {args.base or 'nothing'}"
    )
    try:
        report = discover(
            ship, campaign, base=tuple(args.base), ukc=args.ukc, heldout_fraction=args.heldout, seed=args.seed,
            alpha=args.alpha, progress=lambda m: print("  " + m, flush=True),
        )  # fmt: skip
    except ValueError as e:
        raise InputError(str(e)) from None
    for f in write_discovery_report(report, ship, args.out):
        print(f"wrote {f}")
    print(f"  named: {report.final or 'nothing'}; held-out gap {report.gap_base:.4f} -> {report.gap_final:.4f}")
    for u in report.unexplained:
        print(f"  unexplained: {u['where']} ({u['share']:.0%} of the residual)")
    return 0


def _forcemap_options(sub, fmt) -> None:
    fm = sub.add_parser("forcemap", formatter_class=fmt, help="four-quadrant force map over delta x eps* (beta = gamma = 0)")
    fm.add_argument("--ship", default="kcs", help="built-in ship (kcs, kcs-full) or a ship TOML file")
    fm.add_argument("--coefficients", default=None, help="coefficient file (JSON); default: the ship's")
    fm.add_argument("--ukc", type=float, default=1.0, help="under-keel clearance, fraction of draft (default 1.0)")
    fm.add_argument("--torque-model", default="5.3", choices=["2.9", "5.3", "5.12"])
    fm.add_argument("--delta-max", type=float, default=35.0, help="largest |delta| [deg] (default 35)")
    fm.add_argument("--delta-step", type=float, default=1.0, help="delta step [deg]")
    fm.add_argument("--eps-step", type=float, default=2.0, help="eps* step [deg]")
    fm.add_argument("--out", required=True, help="output folder (forcemap.nc, forcemap.png)")


def _sweep_options(sub, fmt) -> None:
    sw = sub.add_parser("sweep", formatter_class=fmt, help="run a sweep definition file (TOML, or Python with main(argv))")
    sw.add_argument("file", help="sweep file, e.g. sweeps/kcs_forcemap_4q.toml")
    sw.add_argument("--out", required=True, help="output folder")


def _steer_options(sub, fmt) -> None:
    st = sub.add_parser(
        "steer",
        formatter_class=fmt,
        help="steering engine cases: zigzag (Fig. 19a), oil-loss (Fig. 19b), imo, or a scenario TOML",
    )
    st.add_argument("--ship", default="kcs-full", help="built-in ship or ship TOML (default kcs-full)")
    st.add_argument("--case", required=True, help="zigzag | oil-loss | imo | path to a scenario .toml")
    st.add_argument("--out", required=True, help="output folder (result.json, CSV, PNG)")


def _campaign_options(sub, fmt) -> None:
    ca = sub.add_parser(
        "campaign", formatter_class=fmt, help="generate a synthetic captive-test campaign (CSV) from known coefficients"
    )
    ca.add_argument("--ship", default="kcs", help="built-in ship or ship TOML")
    ca.add_argument("--out", required=True, help="campaign CSV to write")
    ca.add_argument("--truth", default=None, help="coefficient file used as the truth (default: the ship's)")
    ca.add_argument("--size", default="paper", choices=["paper", "small"], help="paper: > 400 tests per ukc")
    ca.add_argument("--ukc", type=float, nargs="+", default=[1.0, 0.5, 0.2, 0.1])
    ca.add_argument("--noise", type=float, default=0.02, help="noise sd as a fraction of each component's rms")
    ca.add_argument("--seed", type=int, default=0)
    ca.add_argument("--q4-oscillation", type=float, default=0.0, help="Fig. 11 lateral-force oscillation amplitude")
    ca.add_argument("--null", nargs="*", default=[], help="coefficients set to their null value, e.g. lateral.uplift")


def _fit_options(sub, fmt) -> None:
    fi = sub.add_parser(
        "fit", formatter_class=fmt, help="calibrate every coefficient against a captive-test campaign (CSV or Parquet)"
    )
    fi.add_argument("campaign", help="campaign file (format: docs/files.md, 'Campaign file')")
    fi.add_argument("--ship", default="kcs", help="built-in ship or ship TOML")
    fi.add_argument("--out", required=True, help="output folder (coefficients.json, report.json, report.md, PNG)")
    fi.add_argument("--ukc", type=float, nargs="*", default=None, help="ukc values to fit (default: all in the campaign)")
    fi.add_argument(
        "--start", default="ship", help="start: 'ship' (its coefficients), 'null' (plain model) or a coefficient file"
    )
    fi.add_argument("--no-second-start", action="store_true", help="skip the second start (the local-minimum check)")
    fi.add_argument("--schedule", default="graduated", help="fit schedule: graduated, paper or joint")
    fi.add_argument("--knot-step", type=float, default=15.0, help="uniform knot spacing added to every table [deg]")
    fi.add_argument("--smoothness", type=float, default=0.01, help="weight of the second-difference penalty")
    fi.add_argument("--huber", type=float, default=None, help="Huber threshold on normalised residuals (default: least squares)")
    fi.add_argument("--heldout", type=float, default=0.2, help="fraction of tests held out (by test_id)")
    fi.add_argument("--seed", type=int, default=0, help="seed of the held-out split")
    fi.add_argument("--torque-model", default="5.3", choices=["2.9", "5.3", "5.12"])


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
    di.add_argument("--alpha", type=float, default=0.01, help="family-wise significance level of the score tests")
    di.add_argument("--out", required=True, help="output folder (report.json, report.md, residual_maps.png)")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rudderjax", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    fmt = argparse.ArgumentDefaultsHelpFormatter
    for options in (_forcemap_options, _sweep_options, _steer_options, _campaign_options, _fit_options, _discover_options):
        options(sub, fmt)
    return parser


def main(argv=None) -> int:
    import jax

    # The command line is an application: it computes in float64 (the library itself never flips it).
    jax.config.update("jax_enable_x64", True)
    args = _parser().parse_args(argv)
    commands = {
        "forcemap": _forcemap,
        "sweep": _sweep,
        "steer": _steer,
        "campaign": _campaign,
        "fit": _fit,
        "discover": _discover,
    }
    try:
        return commands[args.command](args)
    except InputError as e:
        print(f"rudderjax: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
