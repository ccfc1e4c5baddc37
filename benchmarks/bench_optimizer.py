"""The optimiser alone, on the problems the default fit solves: every Levenberg-Marquardt call of a
fit, solved again by ``scipy.optimize.least_squares`` (trf, ``jac=`` the same sparse probe Jacobian
along the same directions, ``x_scale="jac"``, ``tr_solver="lsmr"``) from the same start.

A fit of the package calls :func:`rudderjax.calibration.levenberg_marquardt` many times (the growth
schedule: per cross-validation fold, per candidate effect, per smoothness; the graduated schedule: per
stage and start). This script wraps that function: each call is solved by both optimisers from the
same (problem, start, directions, arguments), timed separately, in alternating order (so that neither
always runs on warm caches); the fit goes on with Levenberg-Marquardt's answer, so it is the fit the
package makes. Per call it records both final losses and times, and the time each needed to reach the
larger of the two final losses (a loss both reach). The summary counts, per campaign, the calls where
each optimiser ends lower (by more than 1e-6 relative), the median and total times, and the time to
the common loss.

The campaigns: the real HMRI KVLCC2 rudder-angle runs (package example data), a small synthetic KCS
campaign (2 % noise), and small campaigns of two of the independent generators
(``benchmarks/generators.py``); schedules: growth (the default) and graduated.

Run:  python benchmarks/bench_optimizer.py [--cases kvlcc2 kcs random-tables other-open-water]
      [--schedules growth graduated] [--json out.json]
"""

import argparse
import json
import sys
import time
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))

CASES = ("kvlcc2", "kcs", "random-tables", "other-open-water")


def trust_region_reflective(problem, z, P, args, *, max_iter=60, tol=1e-10, trace=None):
    """The contract of :func:`rudderjax.calibration.levenberg_marquardt` with scipy's trf: minimise
    |r(z0 + P y)|^2 over y with the sparse probe Jacobian J P; stops on a relative cost reduction below
    ``tol`` (``ftol``) or after ``4 max_iter`` residual evaluations. Returns (z, loss, nfev, converged)."""
    import jax.numpy as jnp
    import numpy as np
    from scipy import sparse
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    z0 = np.asarray(z, float).copy()
    if P.shape[1] == 0:
        r = np.asarray(problem.residuals(jnp.asarray(z0), *args))
        return z0, float(r @ r), 0, True
    Ps = sparse.csr_matrix(P)

    def fun(y):
        r = np.asarray(problem.residuals(jnp.asarray(z0 + P @ y), *args))
        if trace is not None:
            trace.append((time.perf_counter() - t0, float(r @ r)))
        return np.where(np.isfinite(r), r, 1e150)  # trf treats a huge cost as a rejected step

    def jac(y):
        return (problem.jacobian_sparse(jnp.asarray(z0 + P @ y), *args) @ Ps).tocsr()

    out = least_squares(
        fun,
        np.zeros(P.shape[1]),
        jac=jac,
        method="trf",
        x_scale="jac",
        tr_solver="lsmr",
        ftol=tol,
        xtol=1e-12,
        gtol=1e-12,
        max_nfev=4 * max_iter,
    )
    return z0 + P @ out.x, float(out.fun @ out.fun), out.nfev, out.status > 0


def _paired(lm, log):
    """A stand-in for levenberg_marquardt that runs both optimisers and returns LM's answer."""
    import numpy as np

    def both(problem, z, P, args, *, max_iter=60, tol=1e-10, trace=None):
        order = ("lm", "trf") if len(log) % 2 == 0 else ("trf", "lm")
        out, traces, times = {}, {}, {}
        for name in order:
            traces[name] = []
            t = time.perf_counter()
            if name == "lm":
                out[name] = lm(problem, np.array(z, float), P, args, max_iter=max_iter, tol=tol, trace=traces[name])
            else:
                out[name] = trust_region_reflective(
                    problem, np.array(z, float), P, args, max_iter=max_iter, tol=tol, trace=traces[name]
                )
            times[name] = time.perf_counter() - t
        common = max(out["lm"][1], out["trf"][1]) * (1 + 1e-9)
        reach = {k: next((t for t, ls in traces[k] if ls <= common), 0.0) for k in out}
        log.append(
            dict(
                directions=int(P.shape[1]),
                loss_lm=out["lm"][1],
                loss_trf=out["trf"][1],
                time_lm=times["lm"],
                time_trf=times["trf"],
                reach_lm=reach["lm"],
                reach_trf=reach["trf"],
            )
        )
        if trace is not None:
            trace.extend(traces["lm"])
        return out["lm"]

    return both


def _campaign(case):
    import rudderjax as rj

    if case == "kvlcc2":
        ship = rj.load_ship("kvlcc2-hmri")
        return ship, rj.load_campaign("builtin:examples/kvlcc2_hmri_rudder_angle.csv"), None
    if case == "kcs":
        ship = rj.load_ship("kcs")
        return ship, rj.generate_campaign(ship, size="small", noise=0.02, seed=5, ukc=(1.0,)), 1.0
    import generators as gen

    ship, truth, _ = gen.make(case, seed=7)
    camp, _ = gen.campaign(ship, truth, size="small", noise=0.02, seed=7, ukc=(1.0,))
    return ship, camp, 1.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--schedules", nargs="+", default=["growth", "graduated"], choices=["growth", "graduated"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    import numpy as np

    from rudderjax.calibration import fit as fit_module
    from rudderjax.calibration import grower as grower_module
    from rudderjax.calibration import growth as growth_module
    from rudderjax.calibration import schedule as schedules
    from rudderjax.calibration import solver

    rows = []
    for case in args.cases:
        ship, camp, ukc = _campaign(case)
        if ukc is None:
            ukc = float(np.unique(camp.ukc)[0])
        for schedule in args.schedules:
            log = []
            stand_in = _paired(solver.levenberg_marquardt, log)
            fit_module.levenberg_marquardt = growth_module.levenberg_marquardt = grower_module.levenberg_marquardt = stand_in
            try:
                t = time.perf_counter()
                fit_module.fit_ukc(
                    ship, camp, ukc=ukc, schedule=schedules.Growth() if schedule == "growth" else schedules.Staged(schedule)
                )
                wall = time.perf_counter() - t
            finally:
                fit_module.levenberg_marquardt = growth_module.levenberg_marquardt = grower_module.levenberg_marquardt = (
                    solver.levenberg_marquardt
                )
            log = log[2:]  # the first two calls compile (residuals and probes): left out of the figures
            lm = np.array([r["loss_lm"] for r in log])
            tr = np.array([r["loss_trf"] for r in log])
            rel = (lm - tr) / np.maximum(np.minimum(lm, tr), 1e-300)
            t_lm = np.array([r["time_lm"] for r in log])
            t_tr = np.array([r["time_trf"] for r in log])
            r_lm = np.array([r["reach_lm"] for r in log])
            r_tr = np.array([r["reach_trf"] for r in log])
            row = dict(
                case=case,
                schedule=schedule,
                calls=len(log),
                lm_lower=int(np.sum(rel < -1e-6)),
                trf_lower=int(np.sum(rel > 1e-6)),
                lm_lower_1e3=int(np.sum(rel < -1e-3)),
                trf_lower_1e3=int(np.sum(rel > 1e-3)),
                per_call=log,
                worst_lm_excess=float(rel.max(initial=0.0)),
                worst_trf_excess=float(-rel.min(initial=0.0)),
                time_lm_s=float(t_lm.sum()),
                time_trf_s=float(t_tr.sum()),
                median_ratio=float(np.median(t_tr / t_lm)),
                reach_ratio=float(r_tr.sum() / max(r_lm.sum(), 1e-12)),
                fit_wall_s=wall,
                directions=[min(r["directions"] for r in log), max(r["directions"] for r in log)],
            )
            rows.append(row)
            print(
                f"{case:16s} {schedule:9s} {row['calls']:4d} calls ({row['directions'][0]}-{row['directions'][1]} directions): "
                f"lower loss LM {row['lm_lower']}, trf {row['trf_lower']} (by > 1e-3: {row['lm_lower_1e3']}, "
                f"{row['trf_lower_1e3']}; worst excess LM {row['worst_lm_excess']:.2e}, "
                f"trf {row['worst_trf_excess']:.2e}); time LM {row['time_lm_s']:.2f} s, trf {row['time_trf_s']:.2f} s "
                f"(median per call trf/LM {row['median_ratio']:.2f}x; to the common loss {row['reach_ratio']:.2f}x)",
                flush=True,
            )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
