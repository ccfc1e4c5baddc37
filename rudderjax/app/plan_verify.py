"""``rudderjax plan verify``: the Monte-Carlo check of a plan by fits (:mod:`rudderjax.app.plan_verification`).

The fits run as tasks of the study runner (:mod:`rudderjax.app.runlog`) with their results appended to
``--out/runs.jsonl`` as they finish: an interrupted verification resumes, with the finished fits kept,
when the same command is run again. ``verify.json`` and ``verify.md`` are written when every fit is done.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..io import InputError

__all__ = ["verify_command"]


def verify_command(args) -> int:
    from ..planning.plan import read_plan

    if not args.plan:
        raise InputError("plan verify needs --plan (the plan.csv that rudderjax plan wrote)")
    plan = read_plan(args.plan)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {args.out}: is a file; name a folder")
    if args.workers != 0 and args.scheduler is None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise InputError(
                '--workers: Dask distributed is not installed (pip install "rudderjax[studies]"), or use --workers 0'
            ) from None
    from ..planning.criteria import reference_identifiable
    from ..planning.information import candidate_information
    from ..ship import load_ship
    from .plan_verification import shared_runs, summarise, verification_tasks
    from .runlog import RunLog, run_study

    ship = load_ship(args.ship)
    from ..coefficient_files import load_coefficients

    prior = load_coefficients(args.prior) if args.prior else None
    noise = list(args.noise_newtons) if args.noise_newtons else None
    doc = {"plan": str(args.plan), "ship": ship.name, "ukc": {}}
    reused = _reuse_log(args.reuse, out) if args.reuse else None
    log = RunLog(out)
    for u, tests in plan.items():
        print(
            f"rudderjax plan verify: ukc {u:g}, {len(tests)} planned tests against the {args.pool} programme, {args.seeds} "
            f"seeds, {args.randoms} random programmes per seed",
            flush=True,
        )
        info = candidate_information(ship, args.pool, prior=prior, ukc=u, noise=noise)
        targets = [n for n, ok in zip(info.names, reference_identifiable(info)) if ok]
        tasks = verification_tasks(
            ship=args.ship,
            plan=str(Path(args.plan).resolve()),
            ukc=u,
            seeds=args.seeds,
            randoms=args.randoms,
            pool=args.pool,
            prior=None if not args.prior else str(Path(args.prior).resolve()),
            noise=None if noise is None else [*noise, _thrust_noise(ship, prior, u)],
        )
        if reused is not None:
            shared = [r for r in shared_runs(tasks, reused, len(tests)) if log.find({k: r[k] for k in tasks[0]}) is None]
            for r in shared:
                log.add(r)
            print(f"  {len(shared)} fits taken from {Path(args.reuse) / 'runs.jsonl'} (--reuse)", flush=True)
        runs = run_study(
            tasks,
            _run,
            log,
            workers=args.workers,
            scheduler=args.scheduler,
            describe=_describe,
            resume_hint=f"run the same command (--out {args.out})",
        )
        doc["ukc"][f"{u:g}"] = summarise(runs, targets)
    (out / "verify.json").write_text(json.dumps(doc, indent=1))
    (out / "verify.md").write_text(_markdown(doc))
    print(f"wrote {out / 'verify.json'}, {out / 'verify.md'}")
    for u, s in doc["ukc"].items():
        p, rnd = s["programmes"]["plan"], s.get("random_median_error_ratio", float("nan"))
        print(
            f"  ukc {u}: plan error / full programme's: median {p['error_ratio_median']:.3f}, p90 {p['error_ratio_p90']:.3f}; "
            f"coverage {100 * p['coverage_2se']:.1f} %; random median {rnd:.3f}"
        )
    return 0


def _reuse_log(folder, out) -> list:
    """The runs of the verification in ``folder`` (``--reuse``), read whole before anything is written."""
    path = Path(folder) / "runs.jsonl"
    if Path(folder).resolve() == out.resolve():
        raise InputError(f"--reuse {folder}: is --out itself (its fits are reused anyway)")
    if not path.is_file():
        raise InputError(f"--reuse {folder}: no run log {path} (the --out of an earlier 'rudderjax plan verify')")
    runs = []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        try:
            runs.append(json.loads(line))
        except json.JSONDecodeError as e:
            raise InputError(f"{path}, line {i}: not a run of a verification ({e.msg})") from None
        if not isinstance(runs[-1], dict) or "programme" not in runs[-1]:
            raise InputError(f"{path}, line {i}: not a run of a verification (no 'programme')")
    return runs


def _describe(r) -> str:
    return f"seed {r['seed']} {r['programme']}: {r['tests']} tests, fit {r['fit_seconds']:.0f} s"


def _thrust_noise(ship, prior, ukc) -> float:
    from ..planning.information import default_noise

    return float(default_noise(ship, prior, ukc=ukc)[3])


def _run(spec):
    from rudderjax.app.plan_verification import run_task

    return run_task(spec)


def _markdown(doc) -> str:
    lines = [f"# Verification of {doc['plan']} on {doc['ship']}", ""]
    for u, s in doc["ukc"].items():
        lines += [
            f"## ukc {u}: {s['seeds']} hidden truths, {s['values']} values the full programme identifies",
            "",
            "| programme | tests | error / full's: median | p90 | identifiable | ±2 SE coverage "
            "| held-out rms / full's (F_X, F_Y, F_Q) |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, p in s["programmes"].items():
            ratio = ", ".join(f"{x:.3f}" for x in p["heldout_ratio"])
            lines.append(
                f"| {name} | {p['tests']} | {p['error_ratio_median']:.3f} | {p['error_ratio_p90']:.3f} | "
                f"{100 * p['identifiable_fraction']:.1f} % | {100 * p['coverage_2se']:.1f} % | {ratio} |"
            )
        if "random_median_error_ratio" in s:
            lines += [
                "",
                f"Random programmes (median): {s['random_median_error_ratio']:.3f}; the plan is better by "
                f"{100 * s['plan_better_than_random_by']:.1f} %.",
            ]
        lines.append("")
    return "\n".join(lines)
