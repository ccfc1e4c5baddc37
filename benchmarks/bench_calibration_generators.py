"""Calibration on campaigns from generators that are not the project's own (benchmarks/generators.py).

For every campaign (generator x seed; paper size, noise fixed in newtons at 2 % of the KCS campaign's
rms) and schedule ("growth", the default, and "graduated"), at each ukc it prints:

* the held-out R^2 of F_X, F_Y, F_Q (20 % of the tests held out, whole tests; target >= 0.99);
* the +-2 SE coverage of the truth (the truth's tables evaluated at the fit's knots,
  ``relayout(res.coefficients, truth)``) over the identifiable values, for each estimator of
  :data:`rudderjax.calibration.uncertainty.ESTIMATORS` (target >= 90 %): over the values that
  Gauss-Newton calls identifiable (one set for every estimator, so that a wider interval cannot
  win by leaving values out), and the count each estimator itself calls identifiable. The
  estimators are recomputed from public names on the fit's own layout, directions and samples; the
  one the fit reported is checked against ``res.stderr``;
* whether two starts reached the same loss (``res.same_loss``; target: >= 90 % of campaigns; the summary
  also counts those where two independent starts did, not a restart from the lowest), the
  losses, and the fit time.

Run:  python benchmarks/bench_calibration_generators.py [--quick] [--seeds 0 1 2 3] [--ukc 1.0]
      [--generators random-tables other-propeller other-open-water] [--schedules growth graduated]
      [--torque-model auto] [--json results.json] [--save FOLDER]

``--save`` pickles each fit (per ukc) so that the estimators can be recomputed without refitting.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))
import generators as gen  # noqa: E402

_TORQUE = tuple(f"torque.{t}" for t in ("c_P_eps", "c_P_alpha", "F_Q_beta", "F_Q_gamma", "F_Q_eps"))


def _reconstruct(ship, campaign, res, schedule, *, ukc, smoothness, knot_step, torque_model):
    """(problem, z, P, args, rows, clusters, unused, fixed_stderr) of a fit, from public names."""
    import numpy as np

    from rudderjax import calibration as cal
    from rudderjax.calibration.wake import thrust_prior
    from rudderjax.effects import base_directions, effect_directions
    from rudderjax.parameters import BEYOND_PAPER

    problem = cal.Problem(ship, res.coefficients, torque_model=torque_model, smoothness=smoothness)
    index = problem.index
    z = problem.inverse(res.theta)
    fit_mask = np.zeros(len(campaign), bool)
    fit_mask[np.flatnonzero(res.mask)[~res.heldout]] = True
    pts, meas, w, sub = cal.campaign_arrays(campaign, fit_mask, int(fit_mask.sum()))
    scale = cal.component_scales(sub)
    unused = index.matches([t for t in _TORQUE if t not in cal.torque_tables_used(torque_model)])
    wi = index("w_T")
    fixed = {}
    if schedule == "growth":
        layout = cal.start_coefficients(ship, "null", ukc=ukc, knot_step_deg=knot_step)
        table, info = cal.wake_from_thrust(ship, sub, layout.w_T, smoothness=smoothness)
        prior = thrust_prior(table, info, wi)  # the thrust's information on the knots it identifies
        problem = cal.Problem(ship, res.coefficients, torque_model=torque_model, smoothness=smoothness, prior=prior)
        effects = res.model.effects
        separate = "separate_xy" in effects
        pairs = base_directions(index, separate=separate, w_T_knots=np.arange(wi.size))  # every w_T knot fitted
        for name in effects:
            pairs += effect_directions(name, index, separate=separate)
        P = cal.directions_matrix(pairs, index.n)
        factor = res.model.smoothness / smoothness
        problem.set_pattern(pts, np.ones(index.n, bool))
    else:
        # the full-table schedules hold the scalars beyond the paper (jet swirl, suction loss) at their start values
        free = ~unused & ~index.matches(list(BEYOND_PAPER))
        if res.wake.get("identified") is not None:  # the thrust's information on the knots it identifies
            table = cal.wake_from_thrust(
                ship, sub, cal.start_coefficients(ship, None, ukc=ukc, knot_step_deg=knot_step).w_T, smoothness=smoothness
            )[0]
            prior = thrust_prior(table, res.wake, wi)
            problem = cal.Problem(ship, res.coefficients, torque_model=torque_model, smoothness=smoothness, prior=prior)
        P = np.eye(index.n)[:, free]
        factor = 1.0
        problem.set_pattern(pts, free)
    args = tuple(jax.numpy.asarray(a) for a in (pts, meas, w, scale, factor))
    return problem, z, P, args, 3 * pts.shape[1], sub.test_id, unused, fixed


def _errors(ship, campaign, res, schedule, **opts):
    """{estimator: (stderr, identifiable)} recomputed on the fit's layout, directions and samples."""
    import numpy as np

    from rudderjax.calibration import uncertainty as unc
    from rudderjax.parameters import BEYOND_PAPER

    problem, z, P, args, rows, clusters, unused, fixed = _reconstruct(ship, campaign, res, schedule, **opts)
    out = {}
    moved = np.any(P != 0, axis=1)
    for e in unc.ESTIMATORS:
        if schedule == "growth":  # the bias-aware ones with the selection bias of the effects the model left out
            omitted = unc.omitted_directions(problem.index, res.model.effects)
            se, no_grad = unc.direction_errors(problem, z, P, args, rows, estimator=e, clusters=clusters, omitted=omitted)
        else:  # the bias-aware ones with the selection bias of the jet swirl, which the full-table schedules hold
            held = problem.index.matches(list(BEYOND_PAPER))
            se, no_grad = unc.standard_errors(problem, z, moved, args, rows, estimator=e, clusters=clusters, omitted=held)
        for i, s in fixed.items():
            se[i] = s
        ident, _ = unc.identifiability(problem.index, res.theta, se, no_grad & moved, unused, opts["torque_model"])
        out[e] = (se, ident)
    return out


def _row(gname, seed, schedule, u, res, errors, truth, seconds):
    import numpy as np

    from rudderjax.parameters import parameters, relayout

    tv = np.asarray(parameters(relayout(res.coefficients, truth))[0])
    common = errors["gauss-newton"][1]
    cov = {}
    for e, (se, ident) in errors.items():
        zc = np.abs(res.theta - tv)[common] / se[common]
        zo = np.abs(res.theta - tv)[ident] / se[ident]
        cov[e] = {
            "n_common": int(common.sum()),
            "common": float(np.mean(zc <= 2)) if zc.size else float("nan"),
            "n_own": int(ident.sum()),
            "own": float(np.mean(zo <= 2)) if zo.size else float("nan"),
            "worst": float(zc.max()) if zc.size else float("nan"),
        }
    check = {}
    for e, (se, _) in errors.items():  # which estimator the fit reported: the one that matches res.stderr
        ok = np.isfinite(se) & np.isfinite(res.stderr)
        check[e] = float(np.max(np.abs(se[ok] - res.stderr[ok]) / np.maximum(res.stderr[ok], 1e-300))) if ok.any() else 0.0
    return {
        "generator": gname,
        "seed": seed,
        "schedule": schedule,
        "ukc": u,
        "r2": {k: s["cod"] for k, s in res.stats_heldout.items()},  # 1 - SSE/SST of the prediction
        "coverage": cov,
        "same_loss": bool(res.same_loss),
        "same_independent": bool(res.same_loss) and not res.starts[-1]["start"].startswith("restart"),
        "losses": [s["loss"] for s in res.starts],
        "effects": None if res.model is None else res.model.effects,
        "seconds": seconds,
        "reported_vs_recomputed": check,
        "details": {
            "names": list(res.names),
            "theta": res.theta.tolist(),
            "truth": tv.tolist(),
            "stderr": {e: se.tolist() for e, (se, _) in errors.items()},
            "identifiable": {e: ident.tolist() for e, (_, ident) in errors.items()},
        },
    }


def _print_row(r, estimators):
    r2 = " ".join(f"{r['r2'][k]:.4f}" for k in ("F_X", "F_Y", "F_Q"))
    cov = " ".join(f"{100 * r['coverage'][e]['common']:5.1f}" for e in estimators)
    losses = "/".join(f"{x:.5g}" for x in r["losses"])
    extra = "" if r["effects"] is None else " + " + (",".join(r["effects"]) or "nothing")
    n = r["coverage"]["gauss-newton"]["n_common"]
    print(
        f"{r['generator']:17s} {r['seed']:4d} {r['ukc']:4.2g} {r['schedule']:9s} {r2}  {n:4d} "
        f"{cov}  {str(r['same_loss']):5s} {losses:>19s} {r['seconds']:7.1f}{extra}",
        flush=True,
    )


def _summary(rows, estimators):
    import numpy as np

    print("\nTotals per schedule (coverage pooled over all identifiable values of all campaigns):")
    for schedule in sorted({r["schedule"] for r in rows}):
        rs = [r for r in rows if r["schedule"] == schedule]
        r2min = {k: min(r["r2"][k] for r in rs) for k in ("F_X", "F_Y", "F_Q")}
        n99 = sum(all(r["r2"][k] >= 0.99 for k in ("F_X", "F_Y", "F_Q")) for r in rs)
        print(
            f"  {schedule}: {len(rs)} fits; held-out R^2 >= 0.99 in every component in {n99}; lowest "
            + ", ".join(f"{k} {v:.4f}" for k, v in r2min.items())
        )
        for e in estimators:
            n = sum(r["coverage"][e]["n_common"] for r in rs)
            hit = sum(r["coverage"][e]["common"] * r["coverage"][e]["n_common"] for r in rs if r["coverage"][e]["n_common"])
            own_n = sum(r["coverage"][e]["n_own"] for r in rs)
            own = sum(r["coverage"][e]["own"] * r["coverage"][e]["n_own"] for r in rs if r["coverage"][e]["n_own"])
            per = [r["coverage"][e]["common"] for r in rs if r["coverage"][e]["n_common"]]
            print(
                f"    {e:18s} coverage {100 * hit / max(n, 1):5.1f} % of {n} (per fit {100 * min(per):.1f}-"
                f"{100 * max(per):.1f} %; >= 90 % in {sum(p >= 0.9 for p in per)} of {len(per)}); "
                f"own identifiable {own_n}, coverage {100 * own / max(own_n, 1):5.1f} %"
            )
        same = sum(r["same_loss"] for r in rs)
        independent = sum(r.get("same_independent", r["same_loss"]) for r in rs)
        t = np.array([r["seconds"] for r in rs])
        print(
            f"    starts agree in {same} of {len(rs)} ({independent} by independent starts, the others by a restart from the "
            f"lowest); fit time {t.min():.0f}-{t.max():.0f} s (median {np.median(t):.0f} s)"
        )


def _save(folder, gname, seed, schedule, u, res, ukc_all):
    """Pickle a fit's result (what :func:`_reconstruct` needs) to re-evaluate estimators without refitting."""
    import pickle

    names = (
        "coefficients",
        "theta",
        "stderr",
        "model",
        "mask",
        "heldout",
        "wake",
        "names",
        "starts",
        "same_loss",
        "stats_heldout",
        "seconds",
    )
    keep = {"ukc_all": list(ukc_all)} | {k: getattr(res, k) for k in names}
    Path(folder).mkdir(parents=True, exist_ok=True)
    with open(Path(folder) / f"{gname}_{seed}_{schedule}_{u:g}.pkl", "wb") as f:
        pickle.dump(keep, f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small campaigns, one seed: a smoke run")
    ap.add_argument("--seeds", type=int, nargs="+", default=None)
    ap.add_argument("--ukc", type=float, nargs="+", default=[1.0])
    ap.add_argument("--generators", nargs="+", default=list(gen.GENERATORS), choices=list(gen.GENERATORS))
    ap.add_argument("--schedules", nargs="+", default=["growth", "graduated"], choices=["growth", "graduated"])
    ap.add_argument("--torque-model", default="auto", help="the fit's torque model (default auto, as rudderjax fit)")
    ap.add_argument("--json", default=None, help="write every row to this file")
    ap.add_argument("--save", default=None, help="pickle every fit (per ukc) into this folder, to re-evaluate estimators")
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    import rudderjax as rj
    from rudderjax.calibration import uncertainty as unc

    size = "small" if args.quick else "paper"
    seeds = args.seeds if args.seeds is not None else ([0] if args.quick else [0, 1, 2, 3])
    from rudderjax.calibration.schedule import resolve_torque_model

    opts = dict(smoothness=0.01, knot_step=15.0)
    estimators = unc.ESTIMATORS
    print(f"size {size}, ukc {args.ukc}, seeds {seeds}, schedules {args.schedules}; reported estimator: {unc.DEFAULT_ESTIMATOR}")
    print("coverage columns (% within 2 SE, over the Gauss-Newton identifiable values): " + ", ".join(estimators))
    print(
        f"{'generator':17s} {'seed':>4s} {'ukc':>4s} {'schedule':9s} {'R2 F_X  F_Y    F_Q':20s} {'n':>5s} "
        f"{'GN':>5s} {'SW':>5s} {'GN+b':>5s} {'SW+b':>5s}  {'same':5s} {'losses':>19s} {'seconds':>7s}"
    )
    rows = []
    for gname in args.generators:
        for seed in seeds:
            ship, truth, info = gen.make(gname, seed, ukc=args.ukc)
            camp, noise = gen.campaign(ship, truth, ukc=args.ukc, size=size, seed=seed)
            rel = ", ".join(f"{k} {100 * v['relative']:.1f} %" for k, v in noise[args.ukc[0]].items())
            print(f"# {gname} seed {seed}: {info}; {len(camp)} samples; noise relative to the rms: {rel}", flush=True)
            for schedule in args.schedules:
                t0 = time.perf_counter()
                fit = rj.fit_campaign(
                    ship,
                    camp,
                    heldout_fraction=0.2,
                    seed=seed,
                    schedule=rj.calibration.Growth() if schedule == "growth" else rj.calibration.Staged(schedule),
                    smoothness=opts["smoothness"],
                    knot_step_deg=opts["knot_step"],
                    torque_model=args.torque_model,
                )
                fitted_with = resolve_torque_model(args.torque_model, schedule == "growth")
                seconds = time.perf_counter() - t0
                for u, res in fit.per_ukc.items():
                    if args.save:
                        _save(args.save, gname, seed, schedule, u, res, args.ukc)
                    errors = _errors(ship, camp, res, schedule, ukc=u, torque_model=fitted_with, **opts)
                    r = _row(gname, seed, schedule, u, res, errors, truth[u], seconds / len(fit.per_ukc))
                    rows.append(r)
                    _print_row(r, estimators)
                    match = min(r["reported_vs_recomputed"], key=r["reported_vs_recomputed"].get)
                    diff = r["reported_vs_recomputed"][match]
                    if match != unc.DEFAULT_ESTIMATOR:
                        print(
                            f"  note: the fit's stderr is closest to the recomputed {match} (largest relative "
                            f"difference {diff:.2g}), not to {unc.DEFAULT_ESTIMATOR}"
                        )
                    elif diff > 1e-4:
                        print(f"  note: the fit's stderr and the recomputed {match} differ by up to {diff:.2g} (relative)")
                if args.json:
                    Path(args.json).write_text(json.dumps(rows, indent=1))
    _summary(rows, estimators)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
