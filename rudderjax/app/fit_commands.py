"""The command line's calibration commands: ``rudderjax fit``, ``predict`` and ``discover`` (the
parser is :mod:`rudderjax.app.parser`, the dispatch :mod:`rudderjax.app.cli`)."""

from __future__ import annotations

from ..io import InputError

__all__ = ["fit_command", "predict_command", "discover_command"]


def _terms(texts) -> list:
    """The ``--term`` texts as written terms; a one-line error naming the option for a bad one."""
    from ..written_terms import Term

    out = []
    for text in texts:
        try:
            out.append(Term.parse(text))
        except ValueError as e:
            raise InputError(f"--term {text!r}: {e}") from None
    return out


def _fit_schedule(args, load_coefficients):
    """``--schedule`` and the options of a full-table schedule as :class:`rudderjax.calibration.Growth` or
    :class:`~rudderjax.calibration.Staged`; an option the growth does not take is a one-line error."""
    from ..calibration import Growth, Staged

    if args.schedule == "growth":
        given = [
            o for o, v in (("--start", args.start), ("--no-second-start", args.no_second_start), ("--huber", args.huber)) if v
        ]
        if given:
            raise InputError(f"{given[0]} applies to the full-table schedules (--schedule graduated, paper or joint), not growth")
        return Growth(terms=tuple(_terms(args.term)))
    if args.term:
        raise InputError("--term applies to the growth (--schedule growth), not the full-table schedules")
    start = args.start or "ship"
    start = {"null": "null", "ship": None}[start] if start in ("null", "ship") else load_coefficients(start)
    return Staged(args.schedule, start=start, second_start=not args.no_second_start, huber=args.huber)


def fit_command(args) -> int:
    """``rudderjax fit``: a campaign's fit per ukc and its report."""
    from pathlib import Path

    from ..calibration import fit_campaign
    from ..campaign import load_campaign
    from ..coefficient_files import load_coefficients
    from ..ship import load_ship
    from .fit_report import REPORT_FILES, write_fit_report
    from .outputs import check_folder, output_folder

    check_folder(args.out, names=REPORT_FILES, inputs=(args.campaign,))  # before any work
    ship = load_ship(args.ship)
    campaign = load_campaign(args.campaign)
    schedule = _fit_schedule(args, load_coefficients)
    present = sorted({float(u) for u in campaign.ukc}, reverse=True)
    levels = present if not args.ukc else args.ukc
    for u in levels:
        if not any(abs(u - p) <= 1e-9 * max(1.0, p) for p in present):
            raise InputError(f"--ukc {u:g}: the campaign {campaign.source} has no samples there (it has ukc {present})")
    tests = len(set(campaign.test_id.tolist()))
    print(f"rudderjax fit: {campaign.source}: {len(campaign)} samples in {tests} tests, ukc {levels}; ship {ship.name}")
    for u in levels:
        print(f"  start set at ukc {u:g}: {ship.coefficients.how(u)}")
    fit = fit_campaign(
        ship,
        campaign,
        ukc=levels,
        heldout_fraction=args.heldout,
        seed=args.seed,
        progress=lambda m: print("  " + m, flush=True),
        knot_step_deg=args.knot_step,
        smoothness=args.smoothness,
        torque_model=args.torque_model,
        schedule=schedule,
    )
    with output_folder(args.out, names=REPORT_FILES, inputs=(args.campaign,)) as staging:
        files = write_fit_report(fit, campaign, ship, staging)
    for f in files:
        print(f"wrote {Path(args.out) / f.name}")
    for u, r in fit.per_ukc.items():
        if r.model is not None:
            cv = ", ".join(f"{k} {v:.4f}" for k, v in r.model.cv_r2.items())
            print(
                f"  ukc {u:g}: model plain + {r.model.effects or 'nothing'}; cross-validated 1-SSE/SST {cv}; "
                f"{r.model.fitted_values} values fitted"
            )
    for split, stats in (("fit", fit.stats_fit), ("held out", fit.stats_heldout)):
        shown = [
            f"{k} 1-SSE/SST {s['cod']:.4f} nrms {s['nrmse']:.3f} (trend slope {s['slope']:.3f})"
            if s["n"] > 1
            else f"{k} not measured"
            for k, s in stats.items()
        ]
        print(f"  {split}: " + ", ".join(shown))
    bad = [u for u, r in fit.per_ukc.items() if not r.same_loss]
    if bad:
        print(f"  note: at ukc {bad} no two starts reached the same loss (a local minimum is possible); the lowest is kept")
    return 0


def predict_command(args) -> int:
    """``rudderjax predict``: a coefficient set's prediction of a campaign, with the fit report's statistics."""
    from pathlib import Path

    from ..campaign import load_campaign
    from ..coefficient_files import file_torque_model, load_coefficients
    from ..ship import load_ship
    from .outputs import check_folder, output_folder
    from .predict import PREDICT_FILES, write_prediction

    check_folder(args.out, names=PREDICT_FILES, inputs=(args.campaign, args.coefficients))
    ship = load_ship(args.ship)
    campaign = load_campaign(args.campaign)
    coefficients = load_coefficients(args.coefficients) if args.coefficients else ship.coefficients
    torque_model = args.torque_model or file_torque_model(args.coefficients) or "5.3"
    with output_folder(args.out, names=PREDICT_FILES, inputs=(args.campaign, args.coefficients)) as staging:
        files, doc = write_prediction(ship, campaign, coefficients, staging, torque_model=torque_model)
    for f in files:
        print(f"wrote {Path(args.out) / f.name}")
    for k, s in doc["components"].items():
        shown = f"1-SSE/SST {s['cod']:.4f} nrms {s['nrmse']:.3f} rmse {s['rmse']:.4g}" if s["measured"] else ""
        shown += f" (trend slope {s['slope']:.3f}, R2 {s['trend_r2']:.4f})" if s["measured"] else ""
        print(f"  {k}: " + (shown if s["measured"] else "not measured"))
    for k, v in doc.get("verdicts", {}).items():
        print(
            f"  {k}: {v['verdict']}"
            + (f" (misfit mostly at {v['where']})" if "where" in v and "noise" not in v["verdict"] else "")
        )
    return 0


def discover_command(args) -> int:
    """``rudderjax discover``: the discrepancy workflow and its report."""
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
            ship,
            campaign,
            base=tuple(args.base),
            ukc=args.ukc,
            heldout_fraction=args.heldout,
            seed=args.seed,
            min_z=args.min_z,
            progress=lambda m: print("  " + m, flush=True),
        )
    except ValueError as e:
        raise InputError(str(e)) from None
    for f in write_discovery_report(report, ship, args.out):
        print(f"wrote {f}")
    print(f"  named: {report.final or 'nothing'}; held-out gap {report.gap_base:.4f} -> {report.gap_final:.4f}")
    for u in report.unexplained:
        print(f"  unexplained: {u['where']} ({u['share']:.0%} of the residual)")
    for k in report.attribution.get("collateral", []):
        print(
            f"  {k} follows {' and '.join(report.attribution['own'])}: fitted alone it loses "
            f"{report.attribution['removed_alone'][k]:.0%} of its misfit"
        )
    return 0
