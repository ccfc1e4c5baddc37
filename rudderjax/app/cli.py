"""Command line: ``rudderjax forcemap | sweep | steer | campaign | fit | predict | discover | manoeuvre | plan``
(each ``--out DIR``)."""

from __future__ import annotations

import math
import sys

from ..io import InputError
from .fit_commands import discover_command, fit_command, predict_command
from .parser import build_parser

__all__ = ["main"]


def _file_input(value):
    """A ``--ship`` or ``--case`` value that is a file (not a built-in name), for the overwrite check."""
    from pathlib import Path

    return value if value and Path(value).is_file() else None


def _check_nulls(names, option="--null"):
    if not names:
        return  # (synthetic imports the model: not needed to check nothing)
    from ..synthetic import NULLABLE

    unknown = [n for n in names if n not in NULLABLE]
    if unknown:
        raise InputError(f"{option} {' '.join(unknown)}: unknown coefficient(s); choose from {', '.join(NULLABLE)}")


def _parse_effects(specs, option="--effect") -> list:
    """``NAME[=AMPLITUDE]`` strings as (name, amplitude) pairs, checked against the effect library."""
    if not specs:
        return []
    from ..effects import EFFECTS

    out = []
    for spec in specs:
        name, _, amp = spec.partition("=")
        if name not in EFFECTS:
            raise InputError(f"{option} {spec}: unknown effect {name!r}; choose from {', '.join(EFFECTS)}")
        try:
            amplitude = float(amp) if amp else 1.0
        except ValueError:
            amplitude = float("nan")
        if not math.isfinite(amplitude):
            raise InputError(f"{option} {spec}: the amplitude must be a finite number (NAME=AMPLITUDE, e.g. {name}=0.5)")
        out.append((name, amplitude))
    return out


def _axis_count(option, span, step, minimum=2):
    """Values of np.arange over ``span`` [deg] at ``step``, checked before the array is built."""
    count = int(span / step + 1e-9) + 1
    if count < minimum:
        raise InputError(f"{option} {step:g}: gives {count} value(s) over {span:g} deg; the map needs at least {minimum}")
    return count


def _forcemap(args) -> int:
    import numpy as np

    from ..coefficient_files import file_torque_model, load_coefficients
    from ..ship import load_ship
    from .outputs import check_folder, output_folder
    from .startup import defer_dask, defer_distributed

    _check_nulls(args.null)
    n_delta = _axis_count("--delta-step", 2 * args.delta_max, args.delta_step)
    n_eps = _axis_count("--eps-step", 360.0, args.eps_step)
    if n_delta * n_eps > args.max_points:
        raise InputError(
            f"--delta-step {args.delta_step:g}, --eps-step {args.eps_step:g}: {n_delta} x {n_eps} = {n_delta * n_eps:,} points "
            f"exceed --max-points {args.max_points:,} (raise it to compute the map)"
        )
    if args.format == "zarr":
        _need_zarr()
    inputs = [_file_input(args.ship), args.coefficients]
    names = ("forcemap.zarr" if args.format == "zarr" else "forcemap.nc", "forcemap.png")
    check_folder(args.out, inputs=inputs, names=names)
    print(f"rudderjax forcemap: {args.ship}, {n_delta} rudder angles x {n_eps} loading angles, ukc {args.ukc:g}", flush=True)
    defer_dask()  # the map is NumPy arrays; a Zarr store imports dask itself
    defer_distributed()  # writing netCDF asks for dask's scheduler: "threaded" until distributed is imported
    from .forcemap_job import run_forcemap

    ship = load_ship(args.ship)
    coefficients = load_coefficients(args.coefficients) if args.coefficients else None
    torque_model = args.torque_model or file_torque_model(args.coefficients) or "5.3"
    delta = np.arange(-args.delta_max, args.delta_max + 1e-9, args.delta_step)
    eps = np.arange(-180.0, 180.0 + 1e-9, args.eps_step)
    with output_folder(args.out, inputs=inputs, names=names) as staging:
        ds, files = run_forcemap(
            ship,
            coefficients,
            delta=delta,
            eps_star=eps,
            ukc=args.ukc,
            torque_model=torque_model,
            out_dir=staging,
            null=tuple(args.null),
            nondimensional=args.nondimensional,
            fmt=args.format,
            history=args.history,
        )
    _wrote(args.out, files)
    return 0


def _need_zarr():
    import importlib.util

    if importlib.util.find_spec("zarr") is None:
        raise InputError("--format zarr: needs the zarr package (pip install 'rudderjax[zarr]')")


def _history(argv) -> str:
    """The command line as run, for the CF ``history`` attribute of netCDF and Zarr outputs."""
    import datetime
    import shlex

    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{now}: rudderjax " + " ".join(shlex.quote(str(a)) for a in argv)


def _wrote(out, files) -> None:
    from pathlib import Path

    for f in files:
        print(f"wrote {Path(out) / Path(f).name}")


def _sweep(args) -> int:
    from .outputs import check_folder
    from .startup import defer_dask, defer_distributed
    from .sweepfile import run_sweep_file

    check_folder(args.out)
    print(f"rudderjax sweep: {args.file}", flush=True)
    defer_dask()  # the sweeps' Datasets are NumPy arrays; a Zarr store imports dask itself
    defer_distributed()
    files = run_sweep_file(args.file, args.out, max_points=args.max_points, history=args.history, echo=print)
    for f in files:
        print(f"wrote {f}")
    return 0


def _steer(args) -> int:
    import json
    from pathlib import Path

    from .outputs import check_folder, output_folder
    from .steering_cases import CASES, check_case, steer_case

    check_case(args.case)
    check_folder(args.out)
    what = args.case if args.case in CASES else f"scenario {args.case}"
    print(f"rudderjax steer: {what}, ship {args.ship} (a first run compiles for up to a minute; later runs reuse it)", flush=True)
    with output_folder(args.out, inputs=[_file_input(args.ship), _file_input(args.case)]) as staging:
        result = steer_case(args.case, args.ship, staging)
        files = sorted(p.name for p in Path(staging).iterdir())
    print(json.dumps(result, indent=1)[:4000])
    _wrote(args.out, files)
    return 0


def _campaign(args) -> int:
    from ..campaign import write_campaign
    from ..coefficient_files import load_coefficients
    from ..ship import load_ship
    from ..synthetic import generate_campaign
    from .outputs import check_file, output_file

    _check_nulls(args.null)
    effects = _parse_effects(args.effect)
    inputs = [_file_input(args.ship), args.truth, args.plan]
    check_file(args.out, force=args.force, inputs=inputs)
    plan = None
    if args.plan:
        from ..planning.plan import read_plan

        plan = read_plan(args.plan)
    what = f"the plan {args.plan} ({sum(len(v) for v in plan.values())} tests)" if plan else f"{args.size} programme"
    print(f"rudderjax campaign: {what} on {args.ship}, ukc {list(plan) if plan else args.ukc}", flush=True)
    ship = load_ship(args.ship)
    truth = load_coefficients(args.truth) if args.truth else None
    options = dict(
        size=args.size,
        noise=args.noise,
        seed=args.seed,
        q4_oscillation=args.q4_oscillation,
        null=tuple(args.null),
        effects=effects,
        effect_seed=args.effect_seed,
        torque_model=args.torque_model,
        noise_newtons=args.noise_newtons,
    )
    try:
        if plan is None:
            c = generate_campaign(ship, truth, ukc=tuple(args.ukc), **options)
        else:  # one campaign per planned ukc, each with its own tests and seed, then joined
            from ..campaign import concatenate

            parts = [
                generate_campaign(ship, truth, ukc=(u,), tests=t, **{**options, "seed": args.seed + k})
                for k, (u, t) in enumerate(plan.items())
            ]
            c = concatenate(parts)
    except ValueError as e:
        raise InputError(f"campaign: {e}") from None
    with output_file(args.out, force=args.force, inputs=inputs) as partial:
        write_campaign(partial, c)
    tests = len(set(c.test_id.tolist()))
    hidden = "".join(f", effect {n}={a:g}" for n, a in effects)
    if effects and args.effect_seed is not None:
        hidden += f" (random shapes, seed {args.effect_seed})"
    noise = f"noise {args.noise:g} x rms" if args.noise_newtons is None else f"noise {args.noise_newtons} N"
    levels = list(plan) if plan else args.ukc
    print(
        f"wrote {args.out}: {len(c)} samples in {tests} tests, ukc {levels}, {noise}, seed {args.seed}, "
        f"torque model {args.torque_model}{hidden}"
    )
    return 0


def _manoeuvre(args) -> int:
    import json
    from pathlib import Path

    from .manoeuvre_cases import run_manoeuvre_case
    from .outputs import check_folder, output_folder

    if args.case == "replay" and not args.input:
        raise InputError("--case replay needs --input FILE (columns t, delta_deg, n)")
    check_folder(args.out)
    print(f"rudderjax manoeuvre: {args.case}, ship {args.ship} (a first run compiles for up to a minute)", flush=True)
    options = dict(
        angle=args.angle,
        check=args.check,
        first=args.first,
        input=args.input,
        speed=args.speed,
        n=args.n,
        rudder=args.rudder,
        propeller=args.propeller,
        steering=args.steering,
        gear_torque_kNm=args.gear_torque,
        duration=args.duration,
        dt=args.dt,
        x_form=args.x_form,
    )
    with output_folder(args.out, inputs=[_file_input(args.ship), _file_input(args.input)]) as staging:
        result = run_manoeuvre_case(args.ship, args.case, staging, **options)
        files = sorted(p.name for p in Path(staging).iterdir())
    print(json.dumps(result, indent=1)[:4000])
    _wrote(args.out, files)
    return 0


def _parse_costs(specs) -> dict:
    from ..programme import TEST_TYPES

    out = {}
    for spec in specs:
        name, _, value = spec.partition("=")
        if name not in TEST_TYPES:
            raise InputError(f"--cost {spec}: unknown test type {name!r}; choose from {', '.join(TEST_TYPES)}")
        try:
            cost = float(value)
        except ValueError:
            cost = float("nan")
        if not (math.isfinite(cost) and cost > 0):
            raise InputError(f"--cost {spec}: the cost must be a finite number > 0 (TYPE=COST, e.g. {name}=2)")
        out[name] = cost
    return out


def _plan(args) -> int:
    from pathlib import Path

    from ..coefficient_files import load_coefficients
    from ..planning.criteria import criterion_named
    from ..ship import load_ship
    from .outputs import check_folder, output_folder
    from .plan_report import PLAN_FILES, write_plan_report

    if args.action == "verify":
        from .plan_verify import verify_command

        return verify_command(args)
    if args.budget is None:
        raise InputError("plan needs --budget (the number of tests per ukc, or their total cost with --cost)")
    costs = _parse_costs(args.cost)
    if args.criterion == "Ds" and not args.targets:
        raise InputError("--criterion Ds needs --targets (the coefficients of interest, e.g. --targets lateral.K_m)")
    if args.max_runs is not None and not args.repeats:
        raise InputError("--max-runs applies with --repeats only (without it every test runs once)")
    if args.targets and args.criterion != "Ds":
        raise InputError(f"--targets applies to --criterion Ds only (got --criterion {args.criterion})")
    inputs = (_file_input(args.ship), args.prior)
    check_folder(args.out, names=PLAN_FILES, inputs=inputs)
    ship = load_ship(args.ship)
    prior = load_coefficients(args.prior) if args.prior else None
    print(
        f"rudderjax plan: {args.budget:g} tests per ukc {args.ukc} from the {args.pool} pool on {ship.name}, "
        f"criterion {args.criterion}",
        flush=True,
    )
    from ..planning import plan_tests

    try:
        result = plan_tests(
            ship,
            args.budget,
            prior=prior,
            ukc=tuple(args.ukc),
            criterion=criterion_named(args.criterion, args.targets),
            pool=args.pool,
            reference=args.reference,
            repeats=args.repeats,
            max_runs=args.max_runs,
            costs=costs,
            robust=args.robust,
            noise=args.noise_newtons,
            exchange_passes=args.exchange_passes,
            random_programmes=args.random,
            seed=args.seed,
            torque_model=args.torque_model,
            progress=lambda m: print("  " + m, flush=True),
        )
    except ValueError as e:
        raise InputError(f"plan: {e}") from None
    with output_folder(args.out, names=PLAN_FILES, inputs=inputs) as staging:
        write_plan_report(result, ship.name, staging, history=args.history)
    for f in PLAN_FILES:
        print(f"wrote {Path(args.out) / f}")
    for u, r in result.report.items():
        p = r["plan"]
        print(
            f"  ukc {u:g}: {r['tests']} tests; SE / full programme's: median {p['se_ratio_median']:.3f}, p90 "
            f"{p['se_ratio_p90']:.3f}; {p['identifiable']} of {p['reference_identifiable']} still identifiable; random "
            f"median {r['random']['median_of_medians']:.3f}; efficiency {r['certificate']['efficiency']:.3f}"
        )
    return 0


def main(argv=None) -> int:
    """Run ``rudderjax COMMAND ...``; returns the exit status: 0, 2 for a usage or input error (one line
    on stderr), 130 when interrupted."""
    import warnings

    from .arguments import print_warning_line
    from .outputs import Interrupted

    try:
        args = build_parser(__doc__).parse_args(argv)
    except SystemExit as e:  # --help (0) or a usage error (2), already printed
        return e.code if isinstance(e.code, int) else 0 if e.code is None else 2
    args.history = _history(sys.argv[1:] if argv is None else argv)
    import jax

    from .compilation_cache import enable_compilation_cache

    # The command line is an application: it computes in float64 (the library itself never flips it)
    # and keeps its compiled programs in JAX's persistent cache, so that a second run starts fast.
    jax.config.update("jax_enable_x64", True)
    enable_compilation_cache()
    commands = {
        "forcemap": _forcemap,
        "sweep": _sweep,
        "steer": _steer,
        "campaign": _campaign,
        "fit": fit_command,
        "predict": predict_command,
        "discover": discover_command,
        "manoeuvre": _manoeuvre,
        "plan": _plan,
    }
    with warnings.catch_warnings():
        warnings.showwarning = print_warning_line
        try:
            return commands[args.command](args)
        except InputError as e:
            print(f"rudderjax: error: {e}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as e:
            what = str(e) if isinstance(e, Interrupted) else "--out is as it was before the command"
            print(f"rudderjax: interrupted; {what}", file=sys.stderr)
            return 130


if __name__ == "__main__":
    sys.exit(main())
