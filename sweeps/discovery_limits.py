"""Sweep: detection limits of the discrepancy workflow, per effect, and its false-alarm rate.

For every effect of the library, synthetic campaigns (small programme, 2 % noise, KCS, ukc 1.0) are
generated from the plain model with that effect present at amplitudes AMPLITUDES (1 = the effect's
nominal example, rudderjax.effects), for SEEDS; the workflow runs on each. An effect counts as
detected at an amplitude when it is the first effect named for every seed. Controls (noise only) over
CONTROL_SEEDS give the false-alarm rate (the share of controls in which anything is named).

Copy and edit. Install:  pip install -e ".[studies]"   (Dask distributed). Run:

    python sweeps/discovery_limits.py --out DIR [--effects E ...] [--workers W | --serial | --scheduler ADDRESS]

Each run is a task on Dask distributed (sweeps/runlog.py): a LocalCluster of W worker processes (default:
one per CPU core), the existing cluster of a scheduler, or this process alone (--serial). Resumable:
finished runs are kept in DIR/runs.jsonl and skipped (Ctrl-C stops, the same command resumes). Writes
DIR/limits.json and DIR/limits.md.
"""

import argparse
import json
from pathlib import Path

from runlog import RunLog, add_study_arguments, run_study

import rudderjax as rj
from rudderjax.discovery import EFFECTS, discover, plain_coefficients, with_effect
from rudderjax.synthetic import generate_campaign

SHIP = "kcs"
AMPLITUDES = (0.25, 0.5, 1.0, 2.0, 4.0)
SEEDS = (11, 12)
CONTROL_SEEDS = (21, 22, 23, 24, 25, 26)
NOISE = 0.02


def run_one(task: dict) -> dict:
    """One run: the workflow on a campaign with ``task["effect"]`` (None: a control) at ``task["amplitude"]``."""
    effect, amplitude, seed = task["effect"], task["amplitude"], task["seed"]
    ship = rj.load_ship(SHIP)  # per task (0.5 s): a task's globals reach a worker by value, a cache would not last
    truth = plain_coefficients(ship)
    if effect is not None:
        truth = with_effect(truth, effect, amplitude)
    camp = generate_campaign(
        ship,
        rj.CoefficientsByUKC(ukc=(1.0,), sets=(truth,)),
        size="small",
        noise=NOISE,
        seed=seed,
        ukc=(1.0,),
        torque_model="combined",
    )
    rep = discover(ship, camp)
    first = rep.steps[0] if rep.steps else None
    return {
        "effect": effect,
        "amplitude": amplitude,
        "seed": seed,
        "named": rep.final,
        "first": first.effect if first else None,
        "gap_base": rep.gap_base,
        "gap_after_first": first.gap_after if first else rep.gap_base,
        "gap_final": rep.gap_final,
        "unexplained": len(rep.unexplained),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--effects", nargs="*", default=None, help="subset of effects (default: all)")
    add_study_arguments(parser)
    args = parser.parse_args(argv)
    out = Path(args.out)
    log = RunLog(out)
    tasks = [{"effect": None, "amplitude": 0.0, "seed": s} for s in CONTROL_SEEDS]
    effects = args.effects or list(EFFECTS)
    tasks += [{"effect": e, "amplitude": a, "seed": s} for e in effects for a in AMPLITUDES for s in SEEDS]
    describe = lambda r: (  # noqa: E731
        f"{r['effect'] or 'control'} A={r['amplitude']:g} seed={r['seed']}: first {r['first']}, "
        f"gap {r['gap_base']:.4f} -> {r['gap_after_first']:.4f}"
    )
    run_study(tasks, run_one, log, workers=args.workers, scheduler=args.scheduler, describe=describe)
    done = log.runs
    controls = [r for r in done if r["effect"] is None]
    result = {
        "noise": NOISE,
        "false_alarm_rate": sum(bool(r["named"]) for r in controls) / max(len(controls), 1),
        "controls": len(controls),
        "effects": {},
    }
    lines = [
        "| effect | named first for every seed from amplitude | and the gap halved from | named first (seeds) per amplitude |",
        "|---|---|---|---|",
    ]
    for e in effects:
        named = halved = None
        counts = []
        for a in sorted(AMPLITUDES):
            runs = [r for r in done if r["effect"] == e and r["amplitude"] == a]
            first = [r["first"] == e for r in runs]
            half = [r["first"] == e and r["gap_after_first"] <= 0.5 * r["gap_base"] for r in runs]
            counts.append(f"{sum(first)}/{len(runs)} at {a:g}")
            named = a if named is None and runs and all(first) else named
            halved = a if halved is None and runs and all(half) else halved
        result["effects"][e] = {
            "detection_limit": named,
            "gap_halved_from": halved,
            "runs": [r for r in done if r["effect"] == e],
        }
        show = lambda x: f"> {max(AMPLITUDES):g}" if x is None else f"{x:g}"  # noqa: E731
        lines.append(f"| {e} | {show(named)} | {show(halved)} | {', '.join(counts)} |")
    wrong = [r for r in done if r["effect"] and r["first"] not in (None, r["effect"])]
    runs_total = sum(1 for r in done if r["effect"])
    detail = "".join(f"; {r['effect']} at {r['amplitude']:g} (seed {r['seed']}) named {r['first']}" for r in wrong)
    lines.append(f"\nMisnamed first: {len(wrong)} of {runs_total} runs{detail}.")
    lines.append(f"\nFalse alarms on {len(controls)} noise-only controls: {result['false_alarm_rate']:.0%}.")
    (out / "limits.json").write_text(json.dumps(result, indent=1))
    (out / "limits.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
