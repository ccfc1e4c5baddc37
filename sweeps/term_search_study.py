"""Sweep: what the term search (rudderjax.discovery.terms) writes on campaigns with a planted term the effect
library lacks, and on effect-free controls, with the true model as the base (an oracle base).

Each planted campaign is a small KCS campaign (about 30 tests) from the plain model plus one written term
(:mod:`rudderjax.written_terms`) of six kinds, at two amplitudes, two noise levels (1 and 3 % of each
component's rms) and two seeds (48 campaigns):

* ``drag x cos 2delta`` on F_X (a term proportional to a part of the drag),
* ``jet_chord x cos beta`` on F_X (a slipstream force that depends on the drift),
* ``drag x sign delta`` on F_X (a drag asymmetric in delta),
* ``lift x sin 2alpha`` on F_Y (a term proportional to a part of the lift),
* ``q_torque x sin gamma`` on F_Q (a torque term in gamma),
* ``lift x cos eps*`` on F_Y (a lift that depends on the propeller loading, as a K_m(eps*) would give).

The search runs on the planted component with the truth without the term as the base: it measures what the
search can find, not what the whole workflow finds after a fit of the library (``discover`` runs the same
search on its final model's residual). A campaign counts as *closed* when the written terms halve the
cross-validated error of the residual, and as *planted* when the first written term is the planted one or
one the samples cannot tell from it. The controls are plain-model campaigns (seeds 1000...); a control
counts as a false alarm when the search writes anything on F_X, F_Y or F_Q.

Run:  python sweeps/term_search_study.py --out DIR [--controls 100] [--seeds 0 1]

Resumable: finished runs are kept in DIR/runs.jsonl and skipped. Writes DIR/summary.md.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import rudderjax as rj  # noqa: E402
from rudderjax.discovery.terms import search_terms  # noqa: E402
from rudderjax.written_terms import Term, with_terms  # noqa: E402

KINDS = (
    (Term("drag", "delta", "cos2", "F_X"), 0.3),
    (Term("jet_chord", "beta", "cos", "F_X"), 0.05),
    (Term("drag", "delta", "sign", "F_X"), 0.3),
    (Term("lift", "alpha", "sin2", "F_Y"), 0.1),
    (Term("q_torque", "gamma", "sin", "F_Q"), 0.02),
    (Term("lift", "eps_star", "cos", "F_Y"), 0.1),
)
AMPLITUDES = (0.5, 1.0)  # times the nominal amplitude of each kind
NOISES = (0.01, 0.03)


def _campaign(ship, coefficients, seed, noise):
    truth = rj.CoefficientsByUKC(ukc=(1.0,), sets=(coefficients,))
    return rj.generate_campaign(ship, truth, size="small", noise=noise, seed=seed, ukc=(1.0,), torque_model="5.3")


def planted_run(ship, plain, term, nominal, scale, noise, seed) -> dict:
    camp = _campaign(ship, with_terms(plain, [term], [scale * nominal]), seed, noise)
    t0 = time.perf_counter()
    found = search_terms(ship, plain, camp, term.component, torque_model="5.3", bootstrap=20, seed=seed)
    first = found.terms[0] if found.terms else None
    planted = first is not None and (first == term or term.formula in found.ambiguous[0])
    return {
        "kind": term.name,
        "amplitude": scale * nominal,
        "noise": noise,
        "seed": seed,
        "written": found.formula,
        "first": None if first is None else first.name,
        "planted": bool(planted),
        "closed": bool(found.cv_after <= 0.5 * found.cv_before),
        "cv_before": found.cv_before,
        "cv_after": found.cv_after,
        "frequency": list(found.frequency),
        "seconds": time.perf_counter() - t0,
    }


def workflow_run(ship, plain, term, nominal, scale, noise, seed) -> dict:
    """The whole workflow on a planted campaign: ``discover`` (the library grown, then the term search on
    what it leaves unexplained); what it named and what it wrote on the planted component."""
    camp = _campaign(ship, with_terms(plain, [term], [scale * nominal]), seed, noise)
    t0 = time.perf_counter()
    rep = rj.discover(ship, camp)
    w = next((x for x in rep.written if x["component"] == term.component), None)
    first = w["terms"][0] if w and w["terms"] else None
    planted = first is not None and (first == term.name or term.formula in w["ambiguous"][0])
    return {
        "workflow": term.name,
        "amplitude": scale * nominal,
        "noise": noise,
        "seed": seed,
        "named": list(rep.final),
        "unexplained": [u["where"] for u in rep.unexplained],
        "written": w["formula"] if w else None,
        "planted": bool(planted),
        "closed": bool(w is not None and w["terms"] and w["cv_after"] <= 0.5 * w["cv_before"]),
        "cv_before": None if w is None else w["cv_before"],
        "cv_after": None if w is None else w["cv_after"],
        "seconds": time.perf_counter() - t0,
    }


def control_run(ship, plain, seed) -> dict:
    noise = NOISES[seed % len(NOISES)]
    camp = _campaign(ship, plain, seed, noise)
    written = {}
    for k in ("F_X", "F_Y", "F_Q"):
        found = search_terms(ship, plain, camp, k, torque_model="5.3", bootstrap=0, seed=seed)
        if found.terms:
            written[k] = found.formula
    return {"control": seed, "noise": noise, "written": written}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--controls", type=int, default=100)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument(
        "--workflow",
        action="store_true",
        help="instead: the whole discover workflow (library, then the term search) on each kind at the nominal "
        "amplitude and 1 %% noise, seed 0 (minutes per campaign)",
    )
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "runs.jsonl"
    done = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    keys = {(r.get("kind"), r.get("amplitude"), r.get("noise"), r.get("seed"), r.get("control")) for r in done}
    ship = rj.load_ship("kcs")
    plain = rj.plain_coefficients(ship)
    if args.workflow:
        return _workflow(out, ship, plain)
    tasks = [("planted", t, a, s, n, seed) for t, a in KINDS for s in AMPLITUDES for n in NOISES for seed in args.seeds]
    tasks += [("control", seed) for seed in range(1000, 1000 + args.controls)]
    with log.open("a") as f:
        for i, task in enumerate(tasks):
            if task[0] == "planted":
                _, t, a, s, n, seed = task
                key = (t.name, s * a, n, seed, None)
            else:
                key = (None, None, NOISES[task[1] % len(NOISES)], None, task[1])
            if key in keys:
                continue
            run = planted_run(ship, plain, t, a, s, n, seed) if task[0] == "planted" else control_run(ship, plain, task[1])
            f.write(json.dumps(run) + "\n")
            f.flush()
            done.append(run)
            print(f"[{i + 1}/{len(tasks)}] {json.dumps(run)[:160]}", flush=True)
    (out / "summary.md").write_text(summary(done))
    print((out / "summary.md").read_text())
    return 0


def _workflow(out, ship, plain) -> int:
    log = out / "workflow.jsonl"
    done = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    seen = {r["workflow"] for r in done}
    with log.open("a") as f:
        for i, (t, a) in enumerate(KINDS):
            if t.name in seen:
                continue
            run = workflow_run(ship, plain, t, a, 1.0, NOISES[0], 0)
            f.write(json.dumps(run) + "\n")
            f.flush()
            done.append(run)
            print(f"[{i + 1}/{len(KINDS)}] {json.dumps(run)[:200]}", flush=True)
    lines = ["# The discover workflow on planted terms (library, then the term search)", ""]
    lines += [
        "| planted term | named (library) | unexplained | written | closed | planted form | seconds |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in done:
        lines.append(
            f"| {r['workflow']} | {', '.join(r['named']) or 'nothing'} | {'; '.join(r['unexplained']) or 'nothing'} | "
            f"{r['written'] or '(not searched)'} | {r['closed']} | {r['planted']} | {r['seconds']:.0f} |"
        )
    (out / "workflow.md").write_text("\n".join(lines) + "\n")
    print((out / "workflow.md").read_text())
    return 0


def summary(runs) -> str:
    planted = [r for r in runs if "kind" in r]
    controls = [r for r in runs if "control" in r]
    lines = ["# The term search on planted terms and controls (oracle base)", ""]
    if planted:
        closed = sum(r["closed"] for r in planted)
        right = sum(r["planted"] for r in planted)
        lines += [
            f"Planted: {len(planted)} campaigns; the written terms halve the cross-validated error in {closed} "
            f"({100 * closed / len(planted):.0f} %); the first written term is the planted one or one the samples "
            f"cannot tell from it in {right} ({100 * right / len(planted):.0f} %).",
            "",
            "| planted term | campaigns | closed | planted form | median seconds |",
            "|---|---|---|---|---|",
        ]
        for kind in dict.fromkeys(r["kind"] for r in planted):
            rs = [r for r in planted if r["kind"] == kind]
            secs = float(np.median([r["seconds"] for r in rs]))
            lines.append(
                f"| {kind} | {len(rs)} | {sum(r['closed'] for r in rs)} | {sum(r['planted'] for r in rs)} | {secs:.1f} |"
            )
        misses = [r for r in planted if not r["planted"]]
        if misses:
            lines += ["", "Not the planted form:", ""]
            lines += [
                f"- {r['kind']} (amplitude {r['amplitude']:g}, noise {r['noise']:g}): wrote {r['written'] or 'nothing'}"
                for r in misses
            ]
    if controls:
        alarms = [r for r in controls if r["written"]]
        lines += [
            "",
            f"Controls: {len(controls)} effect-free campaigns; the search wrote something in {len(alarms)} "
            f"({100 * len(alarms) / len(controls):.1f} %).",
        ]
        lines += [f"- control {r['control']}: {r['written']}" for r in alarms]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
