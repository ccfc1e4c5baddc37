"""Sweep: the false-alarm rate of the discrepancy workflow on effect-free controls from varied generators.

Each control is a campaign whose truth is the plain model itself (no library effect present), so
that anything :func:`rudderjax.discover` names is a false alarm. The controls vary everything the
workflow was not tuned to, by seed:

* the ship: the KCS, the KCS with another propeller (Wageningen B4-70 P/D 0.8 or B3-65 P/D 1.0) or the
  KCS with another open-water table (NACA 0018 at aspect ratio 1.2-3.0), from
  ``benchmarks/generators.py``;
* the plain model's constants: K_m in [0.5, 0.7], zeta in [0.8, 1.1], k_H in [0.35, 0.65];
* the noise: 1, 2 or 3 % of each component's rms;
* the size: the small programme (about 30 tests), every tenth control the paper-size one (> 400 tests).

Copy and edit. Install:  pip install -e ".[studies]"   (Dask distributed). Run:

    python sweeps/discovery_controls.py --out DIR [--controls 50] [--first-seed 0] [--workers W | --serial | --scheduler ADDRESS]

Each control is a task on Dask distributed (sweeps/runlog.py): a LocalCluster of W worker processes
(default: one per CPU core), the existing cluster of a scheduler, or this process alone (--serial).
Resumable: finished runs are kept in DIR/runs.jsonl and skipped (Ctrl-C stops, the same command resumes).
Writes DIR/controls.json and DIR/controls.md.
"""

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from runlog import RunLog, add_study_arguments, run_study

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

NOISES = (0.01, 0.02, 0.03)


def control(seed: int, effects: tuple = (), *, effect_seed: int | None = None, size: str | None = None):
    """(ship, campaign, description) of control ``seed``; with ``effects``, the same campaign with those
    library effects present at their nominal size (random shapes from ``effect_seed``, nominal shapes
    without), and ``size`` instead of the control's own (sweeps/discovery_generators.py)."""
    import generators as gen

    import rudderjax as rj
    from rudderjax.discovery import plain_coefficients, with_effect
    from rudderjax.synthetic import generate_campaign

    rng = np.random.default_rng([seed, 7919])
    kind = gen.GENERATORS[seed % 3]
    ship = rj.load_ship("kcs") if kind == "random-tables" else gen.make(kind, seed)[0]
    consts = dict(K_m=float(rng.uniform(0.5, 0.7)), zeta=float(rng.uniform(0.8, 1.1)), k_H=float(rng.uniform(0.35, 0.65)))
    c = plain_coefficients(ship, **consts)
    for k, name in enumerate(effects):
        c = with_effect(c, name, 1.0, seed=None if effect_seed is None else [int(effect_seed), k])
    truth = rj.CoefficientsByUKC(ukc=(1.0,), sets=(c,))
    noise = NOISES[(seed // 3) % 3]
    size = size or ("paper" if seed % 10 == 9 else "small")
    camp = generate_campaign(ship, truth, size=size, noise=noise, seed=seed, ukc=(1.0,), torque_model="combined")
    ship_name = "KCS" if kind == "random-tables" else kind.replace("-", " ") + " KCS"
    return ship, camp, {"ship": ship_name, "noise": noise, "size": size, "tests": len(set(camp.test_id)), **consts}


def run_one(task: dict) -> dict:
    """One control: the workflow on the campaign of control ``task["seed"]``."""
    from rudderjax.discovery import discover

    seed = task["seed"]
    ship, camp, info = control(seed)
    t = time.perf_counter()
    rep = discover(ship, camp)
    return {
        "seed": seed,
        **info,
        "named": rep.final,
        "partial": [s.effect for s in rep.partial],
        "unexplained": [u["where"] for u in rep.unexplained],
        "gap_base": rep.gap_base,
        "cv": dataclasses.asdict(rep.cv),
        "seconds": time.perf_counter() - t,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--controls", type=int, default=50, help="how many controls (seeds S..S+N-1)")
    parser.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help="S, the first control's seed (default 0; 0-49 were used in development, 100 on are fresh)",
    )
    add_study_arguments(parser)
    args = parser.parse_args(argv)
    out = Path(args.out)
    log = RunLog(out)
    describe = lambda r: (  # noqa: E731
        f"seed {r['seed']}, {r['ship']}, {r['size']} ({r['tests']} tests), noise {r['noise']:.0%}: "
        f"named {r['named'] or 'nothing'}, not named {r['partial'] or 'nothing'}"
    )
    seeds = range(args.first_seed, args.first_seed + args.controls)
    tasks = [{"seed": seed} for seed in seeds]
    run_study(tasks, run_one, log, workers=args.workers, scheduler=args.scheduler, describe=describe)
    done = [r for r in log.runs if r["seed"] in seeds]
    alarms = [r for r in done if r["named"]]
    rate = len(alarms) / max(len(done), 1)
    lines = [f"False alarms: {len(alarms)} of {len(done)} effect-free controls named something ({rate:.1%}).", ""]
    lines += ["| ship | size | noise | controls | named something | selected but not named |", "|---|---|---|---|---|---|"]
    groups = sorted({(r["ship"], r["size"], r["noise"]) for r in done})
    for g in groups:
        rs = [r for r in done if (r["ship"], r["size"], r["noise"]) == g]
        lines.append(
            f"| {g[0]} | {g[1]} | {g[2]:.0%} | {len(rs)} | {sum(bool(r['named']) for r in rs)} | "
            f"{sum(bool(r['partial']) for r in rs)} |"
        )
    for r in alarms:
        lines.append(f"\n- seed {r['seed']} ({r['ship']}, {r['size']}, noise {r['noise']:.0%}): named {r['named']}")
    (out / "controls.json").write_text(json.dumps({"false_alarm_rate": rate, "controls": len(done), "runs": done}, indent=1))
    (out / "controls.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
