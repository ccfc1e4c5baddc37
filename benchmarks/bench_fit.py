"""Benchmark of the calibration: rudderjax's Levenberg-Marquardt (sparse forward-mode Jacobians) against
scipy.optimize.least_squares on the same problem, in one run: with a finite-difference Jacobian (what a
user without JAX has), and with the same sparse probe Jacobian (trf, x_scale="jac", tr_solver="lsmr":
the fair comparison of the optimisers alone).

The problem: one ukc of a synthetic KCS campaign (2 % noise), every table value, eta and delta0 free
(the "joint" schedule: one Levenberg-Marquardt run), the same reparameterised residual vector, the
same start. scipy gets the *jitted* JAX residual function, so the comparison measures the Jacobian
strategy and the optimiser, not Python against XLA. Time to same loss: the wall time until each
optimiser's loop first evaluates a loss within 1e-6 (relative) of rudderjax's final loss, both
compiled (scipy's residual is compiled before its clock starts); printed beside it, the ratio
against rudderjax's whole fit_ukc and against its first call (compilation included). Where scipy
never gets there its final loss and total time are printed and the ratio is a lower bound. Also
printed: the cost of one reverse-mode gradient of the loss, and of one forward-mode Jacobian,
relative to one loss evaluation.

Run:  python benchmarks/bench_fit.py [--size small|paper] [--start ship|null] [--method trf|lm] [--jacobian 2-point|probe|both]
"""

import argparse
import sys
import time
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="small", choices=["small", "paper"])
    ap.add_argument("--start", default="ship", choices=["ship", "null"])
    ap.add_argument("--method", default="trf", choices=["trf", "lm"])
    ap.add_argument("--ukc", type=float, default=1.0)
    ap.add_argument("--scipy-limit", type=float, default=600.0, help="stop scipy after this many seconds")
    ap.add_argument("--jacobian", default="both", choices=["2-point", "probe", "both"], help="scipy's Jacobian")
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np
    import scipy
    from scipy.optimize import least_squares

    import rudderjax as rj
    from rudderjax import calibration as cal
    from rudderjax.synthetic import generate_campaign

    ship = rj.load_ship("kcs")
    camp = generate_campaign(ship, size=args.size, noise=0.02, seed=1, ukc=(args.ukc,))
    start = None if args.start == "ship" else "null"
    print(f"campaign: {len(camp)} samples at ukc {args.ukc} ({args.size}); start: {args.start}; scipy {scipy.__version__}")

    # rudderjax: the joint schedule, one start; first call compiles, the second reuses the compilation
    opts = dict(ukc=args.ukc, schedule=cal.Staged("joint", start=start, second_start=False), max_iter=200)
    t0 = time.perf_counter()
    res = cal.fit_ukc(ship, camp, **opts)
    t_cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = cal.fit_ukc(ship, camp, **opts)
    t_fit = time.perf_counter() - t0
    target = res.loss
    lm_trace = res.traces[0][0]  # the one start's one stage: (seconds since its first residual, loss)
    t_rj = next(t for t, ls in lm_trace if ls <= target * (1 + 1e-6))  # the optimiser loop alone
    c0 = cal.start_coefficients(ship, start, ukc=args.ukc)
    problem = cal.Problem(ship, c0, torque_model="5.3", smoothness=0.01, huber=None)
    sub = camp.select(np.isclose(camp.ukc, args.ukc))
    pts, meas, w, sub = cal.campaign_arrays(sub, np.ones(len(sub), bool), len(sub))
    print(
        f"rudderjax LM: loss {target:.8g} after {res.iterations} iterations, within 1e-6 of it after {t_rj:.3f} s "
        f"of the optimiser loop; whole fit_ukc "
        f"{t_fit:.2f} s compiled ({t_cold:.2f} s on the first call, compilation included)"
    )
    scale = cal.component_scales(sub)
    if res.wake["source"].startswith("thrust"):
        table = cal.wake_from_thrust(ship, sub, c0.w_T, smoothness=0.01)[0]
        c0 = rj.Coefficients(w_T=table, longitudinal=c0.longitudinal, lateral=c0.lateral, torque=c0.torque)
    names = problem.names
    free = ~problem.index.matches(["torque.c_P_alpha", "torque.F_Q_eps", "swirl", "suction_loss"])  # as fit_ukc frees them
    if res.wake["source"].startswith("thrust"):
        wi = problem.index("w_T")
        free[wi[res.wake["identified"]]] = False
    args_j = tuple(jnp.asarray(a) for a in (pts, meas, w, scale, 1.0))
    z_all = problem.inverse(np.asarray(rj.parameters.parameters(c0)[0]))
    idx = np.flatnonzero(free)
    loss0 = float(np.sum(np.asarray(problem.residuals(jnp.asarray(z_all), *args_j)) ** 2))
    trace = []
    t_start = [time.perf_counter()]

    def fun(y):
        z = z_all.copy()
        z[idx] = y
        r = np.asarray(problem.residuals(jnp.asarray(z), *args_j))
        trace.append((time.perf_counter() - t_start[0], float(r @ r)))
        if len(trace) % 2000 == 0:
            best = min(ls for _, ls in trace)
            print(f"  scipy: {len(trace)} residual evaluations, {trace[-1][0]:.1f} s, best loss {best:.8g}", flush=True)
        if trace[-1][0] > args.scipy_limit:
            raise TimeoutError
        return r

    fun(z_all[idx])  # compile outside the timing (a favour to scipy)
    problem.set_pattern(pts, free)

    def probe_jac(y):
        z = z_all.copy()
        z[idx] = y
        return problem.jacobian_sparse(jnp.asarray(z), *args_j)[:, idx]

    probe_jac(z_all[idx])  # compiled outside the timing too
    runs = {
        "2-point": dict(jac="2-point", method=args.method, x_scale="jac"),
        "probe Jacobian, lsmr": dict(jac=probe_jac, method="trf", x_scale="jac", tr_solver="lsmr"),
    }
    for label, opts in runs.items():
        if args.jacobian != "both" and not label.startswith(args.jacobian):
            continue
        trace.clear()
        t_start[0] = time.perf_counter()
        try:
            out = least_squares(fun, z_all[idx], max_nfev=200000, xtol=1e-12, ftol=1e-12, **opts)
            loss_sp, nfev, note = float(np.sum(out.fun**2)), out.nfev, ""
        except TimeoutError:
            loss_sp, nfev, note = min(ls for _, ls in trace), len(trace), f" (stopped at the {args.scipy_limit:g} s limit)"
        t_sp = time.perf_counter() - t_start[0]
        reached = [t for t, ls in trace if ls <= target * (1 + 1e-6)]
        print(
            f"scipy least_squares ({opts['method']}, {label}): final loss {loss_sp:.8g}, {nfev} residual evaluations, "
            f"{t_sp:.2f} s{note}; start loss {loss0:.6g}"
        )
        # the fair figure: each optimiser's time to a loss both reach (the larger final loss), and to within
        # 1e-3 of the lower one (where a user would call either converged)
        for what, goal in (
            ("the loss both reach", max(target, loss_sp) * (1 + 1e-9)),
            ("within 1e-3 of the lower final loss", min(target, loss_sp) * (1 + 1e-3)),
        ):
            t_a = next((t for t, ls in lm_trace if ls <= goal), None)
            t_b = next((t for t, ls in trace if ls <= goal), None)
            fmt = lambda t: "never" if t is None else f"{t:.3f} s"  # noqa: E731
            ratio = f" -> scipy / rudderjax {t_b / t_a:.2f}x" if t_a and t_b else ""
            print(f"  time to {what} ({goal:.8g}): rudderjax LM {fmt(t_a)}, scipy {fmt(t_b)}{ratio}")
        if reached:
            print(
                f"  time to rudderjax's loss, optimiser loops: scipy {reached[0]:.3f} s, rudderjax {t_rj:.3f} s -> ratio "
                f"{reached[0] / t_rj:.1f}x; against the whole fit_ukc {reached[0] / t_fit:.1f}x compiled, "
                f"{reached[0] / t_cold:.2f}x on its first call (compilation included)"
            )
        else:
            print(f"  scipy never reached rudderjax's loss; ratio > {t_sp / t_rj:.1f}x (scipy's whole run / rudderjax)")

    # gradient and Jacobian cost relative to one loss evaluation
    z = jnp.asarray(problem.inverse(res.theta))

    def loss(zz):
        r = problem.residuals(zz, *args_j)
        return r @ r

    loss_j = jax.jit(loss)
    grad_j = jax.jit(jax.grad(loss))
    problem.set_pattern(pts, free)
    loss_j(z).block_until_ready()
    grad_j(z).block_until_ready()
    problem.jacobian_sparse(z, *args_j)
    problem.jacobian_dense(z, *args_j).block_until_ready()
    t_l = best_of(lambda: loss_j(z).block_until_ready(), 20)
    t_g = best_of(lambda: grad_j(z).block_until_ready(), 20)
    t_P = best_of(lambda: problem.jacobian_sparse(z, *args_j), 5)
    t_D = best_of(lambda: problem.jacobian_dense(z, *args_j).block_until_ready(), 5)
    print(f"one loss {t_l * 1e3:.2f} ms; reverse-mode gradient {t_g * 1e3:.2f} ms = {t_g / t_l:.1f}x a loss")
    print(
        f"Jacobian ({idx.size} free of {len(names)} parameters): from the probes ({problem.pattern.n_passes} probe passes, "
        f"sparse, what the optimiser uses) {t_P * 1e3:.1f} ms = {t_P / t_l:.0f}x a loss; dense jax.jacfwd {t_D * 1e3:.1f} ms "
        f"= {t_D / t_l:.0f}x; a 2-point finite-difference one costs {idx.size + 1} losses"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
