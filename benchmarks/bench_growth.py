"""Benchmark of the default fit (model growth) against the full-table fit it replaced as the default.

On one synthetic KCS campaign (2 % noise) it runs, in one process, ``fit_campaign`` with the
"graduated" schedule (the 0.1.0 default: every table value, two starts) and with "growth" (the
default), and prints each one's wall time, the ratio, the held-out R^2 of both, and for the growth
its Levenberg-Marquardt calls and iterations (counted by wrapping the solver) and the model chosen.
The graduated fit runs first and compiles the shared residual functions; both are timed as a user
meets them (compilation included) and a second graduated call shows the part that was compilation.

Run:  python benchmarks/bench_growth.py [--size small|paper] [--ukc 1.0 ...]
"""

import argparse
import time

import jax


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="paper", choices=["small", "paper"])
    ap.add_argument("--ukc", type=float, nargs="+", default=[1.0])
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    import rudderjax as rj
    from rudderjax.calibration import grower, growth, solver

    ship = rj.load_ship("kcs")
    camp = rj.generate_campaign(ship, size=args.size, noise=0.02, seed=1, ukc=tuple(args.ukc))
    print(f"campaign: {len(camp)} samples at ukc {args.ukc} ({args.size})", flush=True)
    calls = []
    plain = solver.levenberg_marquardt

    def counted(*a, **kw):
        out = plain(*a, **kw)
        calls.append(out[2])
        return out

    def r2(res):
        return " / ".join(f"{res.stats_heldout[k]['cod']:.4f}" for k in ("F_X", "F_Y", "F_Q"))

    times = {}
    for label, schedule in (("graduated (first call)", "graduated"), ("graduated (again)", "graduated"), ("growth", "growth")):
        growth.levenberg_marquardt = grower.levenberg_marquardt = counted if schedule == "growth" else plain
        t0 = time.perf_counter()
        res = rj.fit_campaign(
            ship, camp, schedule=rj.calibration.Growth() if schedule == "growth" else rj.calibration.Staged(schedule)
        )
        times[label] = time.perf_counter() - t0
        extra = ""
        if schedule == "growth":
            models = {u: r.model.effects for u, r in res.per_ukc.items()}
            extra = f"; {len(calls)} LM calls of the selection, {sum(calls)} iterations; models {models}"
        print(f"{label:24s} {times[label]:8.1f} s   held-out R2 F_X / F_Y / F_Q {r2(res)}{extra}", flush=True)
    growth.levenberg_marquardt = grower.levenberg_marquardt = plain
    ratio = times["growth"] / times["graduated (first call)"]
    print(
        f"growth / graduated (first call): {ratio:.1f}x; growth / graduated (again): "
        f"{times['growth'] / times['graduated (again)']:.1f}x"
    )


if __name__ == "__main__":
    main()
