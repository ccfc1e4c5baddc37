"""Sweep: detection limits of the discrepancy workflow, per effect, and its false-alarm rate.

For every effect of the library, synthetic campaigns (small programme, 2 % noise, KCS, ukc 1.0) are
generated from the plain model with that effect present at amplitudes AMPLITUDES (1 = the effect's
nominal example, rudderjax.effects), for SEEDS; the workflow runs on each. An effect counts as
detected at an amplitude when it is the first effect named for every seed. Controls (noise only) over
CONTROL_SEEDS give the false-alarm rate (the share of controls in which anything is named).

Copy and edit. Run:  python sweeps/discovery_limits.py --out DIR   (resumable: finished runs are kept
in DIR/runs.jsonl and skipped). Writes DIR/limits.json and DIR/limits.md.
"""

import argparse
import json
import time
from pathlib import Path

import jax
from runlog import RunLog

import rudderjax as rj
from rudderjax.discovery import EFFECTS, discover, plain_coefficients, with_effect
from rudderjax.synthetic import generate_campaign

SHIP = "kcs"
AMPLITUDES = (0.25, 0.5, 1.0, 2.0, 4.0)
SEEDS = (11, 12)
CONTROL_SEEDS = (21, 22, 23, 24, 25, 26)
NOISE = 0.02


def run_one(ship, effect, amplitude, seed):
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
        "first": first["effect"] if first else None,
        "gap_base": rep.gap_base,
        "gap_after_first": first["gap_after"] if first else rep.gap_base,
        "gap_final": rep.gap_final,
        "unexplained": len(rep.unexplained),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True)
    parser.add_argument("--effects", nargs="*", default=None, help="subset of effects (default: all)")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    out = Path(args.out)
    log = RunLog(out)
    done = log.runs
    key = lambda r: (r["effect"], r["amplitude"], r["seed"])  # noqa: E731
    have = {key(r) for r in done}
    ship = rj.load_ship(SHIP)
    jobs = [(None, 0.0, s) for s in CONTROL_SEEDS]
    jobs += [(e, a, s) for e in (args.effects or list(EFFECTS)) for a in AMPLITUDES for s in SEEDS]
    for i, job in enumerate(jobs, 1):
        if job in have:
            continue
        t = time.perf_counter()
        r = run_one(ship, *job)
        log.add(r)
        print(f"[{i}/{len(jobs)}] {job[0] or 'control'} A={job[1]:g} seed={job[2]}: first {r['first']}, "
              f"gap {r['gap_base']:.4f} -> {r['gap_after_first']:.4f} ({time.perf_counter() - t:.0f} s)", flush=True)  # fmt: skip
    controls = [r for r in done if r["effect"] is None]
    result = {"noise": NOISE, "false_alarm_rate": sum(bool(r["named"]) for r in controls) / max(len(controls), 1),
              "controls": len(controls), "effects": {}}  # fmt: skip
    lines = [
        "| effect | named first for every seed from amplitude | and the gap halved from | named first (seeds) per amplitude |",
        "|---|---|---|---|",
    ]
    for e in args.effects or list(EFFECTS):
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
