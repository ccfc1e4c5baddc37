"""Sweep: effects outside the library, hidden in campaigns from varied generators (issue 15's target
"an effect outside the library: reported as unexplained in the right component and region, nothing named").

Each run takes an effect-free control of ``sweeps/discovery_controls.py`` (ship, constants, noise and size
by seed) and multiplies one measured component by 1 + ``amplitude`` on one side of the rudder angle, a
shape no library effect has:

* ``F_Y, delta > 0``: the lateral force 15 % larger at starboard rudder angles (an asymmetric rudder or
  hull wake);
* ``F_X, beta > 0``: the longitudinal force 15 % larger in drift to one side.

Shapes tried and dropped because the library does describe them: the longitudinal force larger at
port rudder angles (``separate_xy``'s own neutral angle for F_X makes F_X asymmetric in delta) and the
torque larger at starboard rudder angles (``torque_propulsion``'s c_P(alpha) table, asymmetric).

A run passes when nothing is named, the unexplained list holds that component and no other, and
every one of its rows that names a bin of the effect's angle lies on the effect's side (rows of other
bins, quadrant or test type, say nothing about the side and are not counted against it).

Copy and edit. Install:  pip install -e ".[studies]"   (Dask distributed). Run:

    python sweeps/discovery_outside.py --out DIR [--controls 10] [--first-seed 200] [--workers W | --serial | --scheduler ADDRESS]

Resumable (DIR/runs.jsonl). Writes DIR/outside.json and DIR/outside.md.
"""

import argparse
import dataclasses
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
from discovery_controls import control
from runlog import RunLog, add_study_arguments, run_study

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

OUTSIDE = {
    "F_Y, delta > 0": ("F_Y", "delta"),
    "F_X, beta > 0": ("F_X", "beta"),
}
"""Per effect: the component it multiplies and the angle that is positive where it does."""
AMPLITUDE = 0.15


def hide(camp, effect: str, amplitude: float = AMPLITUDE):
    """The campaign with the outside ``effect`` (:data:`OUTSIDE`) applied to its measured values."""
    comp, axis = OUTSIDE[effect]
    on = (camp.delta if axis == "delta" else np.rad2deg(np.arctan2(-camp.v, camp.u))) > 0
    return dataclasses.replace(camp, **{comp: getattr(camp, comp) * (1 + amplitude * on)})


def _bin(where: str, axis: str):
    m = re.search(axis + r" in \[(-?[\d.]+), (-?[\d.]+)\) deg", where)
    return None if m is None else (float(m.group(1)), float(m.group(2)))


def judge(effect: str, named: list, unexplained: list) -> dict:
    """The run's verdict (module docstring)."""
    comp, axis = OUTSIDE[effect]
    comps = sorted({u.split(",")[0] for u in unexplained})
    bins = [b for u in unexplained if u.startswith(comp + ",") and (b := _bin(u, axis)) is not None]
    wrong_side = [b for b in bins if b[1] <= 0]
    return {
        "nothing_named": not named,
        "right_component": comps == [comp],
        "side_bins": len(bins),
        "wrong_side_bins": len(wrong_side),
        "passed": not named and comps == [comp] and not wrong_side,
    }


def run_one(task: dict) -> dict:
    from rudderjax.discovery import discover

    ship, camp, info = control(task["seed"])
    t = time.perf_counter()
    rep = discover(ship, hide(camp, task["effect"]))
    unexplained = [u["where"] for u in rep.unexplained]
    return {
        "seed": task["seed"],
        "effect": task["effect"],
        **info,
        "named": rep.final,
        "partial": [s.effect for s in rep.partial],
        "unexplained": unexplained,
        "attribution": rep.attribution,
        **judge(task["effect"], rep.final, unexplained),
        "seconds": time.perf_counter() - t,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--controls", type=int, default=10, help="how many controls per effect (seeds S..S+N-1)")
    parser.add_argument("--first-seed", type=int, default=200, help="S, the first control's seed (default 200: fresh)")
    add_study_arguments(parser)
    args = parser.parse_args(argv)
    out = Path(args.out)
    log = RunLog(out)
    seeds = range(args.first_seed, args.first_seed + args.controls)
    tasks = [{"seed": s, "effect": e} for e in OUTSIDE for s in seeds]
    describe = lambda r: (  # noqa: E731
        f"{r['effect']}, seed {r['seed']} ({r['ship']}, {r['size']}, noise {r['noise']:.0%}): named "
        f"{r['named'] or 'nothing'}, unexplained {sorted({u.split(',')[0] for u in r['unexplained']})}"
        f" -> {'passed' if r['passed'] else 'failed'}"
    )
    run_study(tasks, run_one, log, workers=args.workers, scheduler=args.scheduler, describe=describe)
    done = [r for r in log.runs if r["seed"] in seeds and r["effect"] in OUTSIDE]
    lines = [
        f"Effects outside the library: {sum(r['passed'] for r in done)} of {len(done)} runs passed "
        "(nothing named, only the right component unexplained, no bin of its angle on the wrong side).",
        "",
        "| effect | runs | passed | nothing named | right component only | wrong-side bins | F_X/F_Y/F_Q collateral |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in OUTSIDE:
        rs = [r for r in done if r["effect"] == e]
        coll = sum(bool(r["attribution"].get("collateral")) for r in rs)
        lines.append(
            f"| {e} | {len(rs)} | {sum(r['passed'] for r in rs)} | {sum(r['nothing_named'] for r in rs)} | "
            f"{sum(r['right_component'] for r in rs)} | {sum(r['wrong_side_bins'] for r in rs)} | {coll} |"
        )
    for r in done:
        if not r["passed"]:
            lines.append(
                f"\n- {r['effect']}, seed {r['seed']} ({r['ship']}, {r['size']}, noise {r['noise']:.0%}): named "
                f"{r['named'] or 'nothing'}; unexplained {r['unexplained'][:6]}; "
                f"attribution {r['attribution']}"
            )
    (out / "outside.json").write_text(json.dumps({"runs": done}, indent=1))
    (out / "outside.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
