"""Sweep: each library effect hidden alone, and pairs of effects hidden together, in campaigns from three generators.

The campaigns are the effect-free controls of ``sweeps/discovery_controls.py`` (the KCS, the KCS with
another propeller, the KCS with another open-water table; random plain constants; 1-3 % noise) with
library effects present at their nominal size. The shapes are random ones of that size
(:class:`rudderjax.effects.Shapes`, from the task's ``effect_seed``), not the nominal examples the
workflow was developed on.

* singles: every effect of the library in each of the three generators (36 runs);
* pairs: ``--pairs N`` pairs of distinct effects drawn at random (seed 0), each in one generator in turn.

A single is a success when the effect is named first, nothing else is named and the held-out gap is at
least halved; a pair when both effects are named (in either order, alone or as a pair step). Because the
held-out gap holds the noise too (a small effect at 3 % noise cannot halve it), a single is also scored
on the cross-validated error's excess over the noise floor: named first and alone, half the excess
closed (``closed``, the workflow's own measure). "Ambiguous
with" records are kept, so that a mimic named in the effect's place can be told from a miss.

Copy and edit. Install:  pip install -e ".[studies]"   (Dask distributed). Run:

    python sweeps/discovery_generators.py --out DIR [--pairs 24] [--no-singles] [--size small|paper] [--effects E ...]
                                          [--workers W | --serial | --scheduler ADDRESS]

Resumable: finished runs are kept in DIR/runs.jsonl and skipped. Writes DIR/generators.json and
DIR/generators.md.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np
from discovery_controls import control
from runlog import RunLog, add_study_arguments, run_study

SEED0 = 1000  # control seeds from here on: no campaign of discovery_controls.py is reused


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"


def _named(rep) -> list:
    return [e for s in rep.steps for e in s.effect.split("+")]


def run_one(task: dict) -> dict:
    """One run: the workflow on control ``task["seed"]`` with ``task["effects"]`` present."""
    from rudderjax.discovery import discover

    effects = tuple(task["effects"])
    ship, camp, info = control(task["seed"], effects, effect_seed=task["seed"], size=task["size"])
    t = time.perf_counter()
    rep = discover(ship, camp)
    named = _named(rep)
    first = rep.steps[0] if rep.steps else None
    ambiguous = sorted({a for s in rep.steps for a in (s.ambiguous_with or [])})
    alone = len(effects) == 1 and bool(first) and first.effect == effects[0] and named == [effects[0]]
    if len(effects) == 1:
        ok, ok_excess = alone and rep.gap_final <= 0.5 * rep.gap_base, alone and rep.cv.closed >= 0.5
    else:
        ok = ok_excess = set(effects) <= set(named)
    return {
        **info,
        "named": named,
        "first": first.effect if first else None,
        "ambiguous_with": ambiguous,
        "partial": [s.effect for s in rep.partial],
        "unexplained": [u["where"] for u in rep.unexplained],
        "gap_base": rep.gap_base,
        "gap_final": rep.gap_final,
        "closed": rep.cv.closed,
        "success": ok,
        "success_excess": ok_excess,
        "seconds": time.perf_counter() - t,
    }


def tasks_for(effects: list, pairs: int, size: str, *, singles: bool = True) -> list:
    """The tasks: every effect alone in each generator (unless ``singles`` is false), then ``pairs`` random pairs.
    A task's seed depends on its effects only, not on ``size``: the same campaigns at either size."""
    single_tasks = [{"effects": [e], "seed": SEED0 + 3 * i + g, "size": size} for i, e in enumerate(effects) for g in range(3)]
    rng = np.random.default_rng(0)
    drawn = set()
    while len(drawn) < min(pairs, len(effects) * (len(effects) - 1) // 2):
        a, b = sorted(rng.choice(len(effects), 2, replace=False).tolist())
        drawn.add((a, b))
    base = SEED0 + 3 * len(effects)
    pair_tasks = [{"effects": [effects[a], effects[b]], "seed": base + k, "size": size} for k, (a, b) in enumerate(sorted(drawn))]
    return (single_tasks if singles else []) + pair_tasks


def summary(runs: list) -> list:
    singles = [r for r in runs if len(r["effects"]) == 1]
    pairs = [r for r in runs if len(r["effects"]) == 2]
    lines = [
        f"Singles: {sum(r['success'] for r in singles)} of {len(singles)} named first and alone, held-out gap halved; "
        f"{sum(r['success_excess'] for r in singles)} of {len(singles)} named first and alone, excess over the noise "
        "floor halved.",
        f"Pairs: {sum(r['success'] for r in pairs)} of {len(pairs)} with both effects named.",
        "",
        "| effects | ship | noise | named | ambiguous with | gap base -> final | excess closed | success (gap, excess) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        lines.append(
            f"| {' + '.join(r['effects'])} | {r['ship']} | {r['noise']:.0%} | {', '.join(r['named']) or 'nothing'} | "
            f"{', '.join(r['ambiguous_with']) or ''} | {r['gap_base']:.4f} -> {r['gap_final']:.4f} | "
            f"{r['closed']:.0%} | {_yes(r['success'])}, {_yes(r['success_excess'])} |"
        )
    return lines


def main(argv=None):
    from rudderjax.effects import EFFECTS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--pairs", type=int, default=24, help="how many random pairs (default 24)")
    parser.add_argument("--size", choices=("small", "paper"), default="small", help="the programme (default small)")
    parser.add_argument("--effects", nargs="*", default=None, help="subset of effects for the singles and pairs (default: all)")
    parser.add_argument("--no-singles", action="store_true", help="the pairs only")
    add_study_arguments(parser)
    args = parser.parse_args(argv)
    out = Path(args.out)
    log = RunLog(out)
    tasks = tasks_for(args.effects or list(EFFECTS), args.pairs, args.size, singles=not args.no_singles)
    describe = lambda r: (  # noqa: E731
        f"{' + '.join(r['effects'])} in {r['ship']} (noise {r['noise']:.0%}): named {r['named'] or 'nothing'}"
        f"{' ambiguous with ' + ', '.join(r['ambiguous_with']) if r['ambiguous_with'] else ''}, "
        f"gap {r['gap_base']:.4f} -> {r['gap_final']:.4f}, excess closed {r['closed']:.0%}: "
        f"{'ok' if r['success'] else 'MISS'}, excess {'ok' if r['success_excess'] else 'MISS'}"
    )
    runs = run_study(tasks, run_one, log, workers=args.workers, scheduler=args.scheduler, describe=describe)
    lines = summary(runs)
    (out / "generators.json").write_text(json.dumps({"runs": runs}, indent=1))
    (out / "generators.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
