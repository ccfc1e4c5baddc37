"""Benchmark of the force map: rudderjax vs a NumPy transcription vs a scalar Python loop, gradient
cost, compile time, and the peak memory of a chunked 10^8-point map. Prints measured ratios.

Run:  python benchmarks/bench_forcemap.py [--points-1e8] [--x32]
All timings in one run, on the same grid and precision (float64 unless --x32).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--x32", action="store_true", help="float32 instead of float64")
    ap.add_argument("--points-1e8", action="store_true", help="also measure the 10^8-point chunked map (minutes)")
    ap.add_argument("--scalar-points", type=int, default=3000)
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", not args.x32)  # before any array exists: rudderjax is imported below
    import rudderjax as rj

    ship = rj.load_ship("kcs")
    c = ship.coefficients[1.0]
    g = _grid(ship, np.float32 if args.x32 else np.float64)
    res = {"device": str(jax.devices()[0]), "cpu_count": os.cpu_count(), "precision": "float32" if args.x32 else "float64"}
    res["points"] = N = g["d"].size
    ds, first_s, t_map = _time_engine(ship, c)
    out, compile_s, t_jax, t_staged = _time_one_program(ship, c, g["args_j"])
    base = _time_baselines(ship, c, g, args.scalar_points)
    t_loss, t_grad = _time_gradient(ship, c, g["args_j"], out.F_Y)
    t_np, t_scalar = base["t_numpy"], base["t_scalar"]
    agree = max(
        float(np.max(np.abs(np.asarray(a).ravel() - bb)) / np.max(np.abs(bb)))
        for a, bb in zip((out.F_X, out.F_Y, out.F_Q, ds.F_X, ds.F_Y, ds.F_Q), base["forces"] * 2)
    )
    res.update(
        {
            "map_points_per_s": N / t_map,
            "map_first_call_s": first_s,
            "evaluate_points_per_s": N / t_jax,
            "evaluate_staged_points_per_s": N / t_staged,
            "numpy_points_per_s": N / t_np,
            "scalar_loop_math_points_per_s": N / t_scalar["math"],
            "scalar_loop_numpy_points_per_s": N / t_scalar["numpy"],
            "speedup_vs_numpy": t_np / t_map,
            "speedup_vs_scalar_loop_numpy": t_scalar["numpy"] / t_map,
            "speedup_vs_scalar_loop_math": t_scalar["math"] / t_map,
            "evaluate_speedup_vs_numpy": t_np / t_jax,
            "gradient_over_forward": t_grad / t_loss,
            "compile_s": compile_s,
            "max_rel_diff_numpy": agree,
            "max_rel_diff_scalar": base["max_rel_diff_scalar"],
        }
    )
    if args.points_1e8:
        res.update(_chunked_1e8(args.x32))
    _report(res)


AXES = dict(delta=np.arange(-35, 36, 1.0), eps_star=np.arange(-180, 181, 2.0), beta=np.arange(-180, 181, 10.0))


def _grid(ship, dtype):
    """The flat points of the benchmark grid (delta x eps* x beta, gamma = 0) and their JAX copies in ``dtype``."""
    import jax.numpy as jnp

    from rudderjax.forcemap.grid import grid_points, reference_speed

    V = reference_speed(ship)
    d, e, b = np.meshgrid(*(np.deg2rad(AXES[k]) for k in ("delta", "eps_star", "beta")), indexing="ij")
    d, e, b = d.ravel(), e.ravel(), b.ravel()
    u, v, r, n = (np.asarray(x) for x in grid_points(ship, e, b, 0.0 * b, V))
    r = np.broadcast_to(r, u.shape).copy()
    return {"u": u, "v": v, "r": r, "n": n, "d": d, "args_j": [jnp.asarray(x, dtype) for x in (u, v, r, n, d)]}


def _time_engine(ship, c):
    """The force-map engine as force_map runs it: the kinematic grid once, each slab through
    evaluate_grid (three compiled stages, the delta-independent kinematics once per operating
    point), chunks on a thread per core. Returns (dataset, first call [s], best of 7 [s])."""
    from rudderjax.forcemap import force_map

    def engine():
        return force_map(ship, c, **AXES, outputs=("F_X", "F_Y", "F_Q"), progress=False)

    t0 = time.perf_counter()
    ds = engine()
    first_s = time.perf_counter() - t0
    return ds, first_s, best_of(engine, repeat=7)


def _time_one_program(ship, c, args_j):
    """The model as one jitted XLA program (what grad and the calibration use), and the same three
    stages on the flat points, each point on its own (no reuse along delta)."""
    import rudderjax as rj

    fwd = jax.jit(lambda c, *a: rj.evaluate(ship, c, *a))
    t0 = time.perf_counter()
    fwd.lower(c, *args_j).compile()
    compile_s = time.perf_counter() - t0
    out = fwd(c, *args_j)
    jax.block_until_ready(out)
    t_jax = best_of(lambda: jax.block_until_ready(fwd(c, *args_j)))
    jax.block_until_ready(rj.evaluate_staged(ship, c, *args_j)[:3])
    t_staged = best_of(lambda: jax.block_until_ready(rj.evaluate_staged(ship, c, *args_j)[:3]))
    return out, compile_s, t_jax, t_staged


def _time_baselines(ship, c, g, scalar_points):
    """The NumPy transcription on every point and the scalar loops on a sample, scaled to every point."""
    from reference_impls import MATH, NUMPY, as_lists, numpy_force_map, prepare, scalar_forces

    u, v, r, n, d = (g[k] for k in ("u", "v", "r", "n", "d"))
    N = d.size
    tabs, scal = prepare(ship, c)
    Fx, Fy, Fq = numpy_force_map(tabs, scal, u, v, r, n, d)
    t_np = best_of(lambda: numpy_force_map(tabs, scal, u, v, r, n, d), repeat=3)

    rng = np.random.default_rng(0)
    idx = rng.choice(N, size=min(scalar_points, N), replace=False)
    tl = as_lists(tabs)
    t_scalar, sc_agree = {}, {}
    pts = [(float(u[i]), float(v[i]), float(r[i]), float(n[i]), float(d[i])) for i in idx]
    for name, lib, tb in (("math", MATH, tl), ("numpy", NUMPY, tabs)):
        sc = [scalar_forces(tb, scal, *p, lib) for p in pts]
        # best of 3, like every other figure here (a single pass is at the mercy of the machine's noise)
        t_scalar[name] = best_of(lambda tb=tb, lib=lib: [scalar_forces(tb, scal, *p, lib) for p in pts], repeat=3) / idx.size * N
        sc_agree[name] = float(np.max(np.abs(np.array(sc)[:, 1] - Fy[idx])) / np.max(np.abs(Fy)))
    return {"forces": (Fx, Fy, Fq), "t_numpy": t_np, "t_scalar": t_scalar, "max_rel_diff_scalar": max(sc_agree.values())}


def _time_gradient(ship, c, args_j, F_Y):
    """(loss [s], gradient [s]) of a sum of squares over every point, each one jitted program."""
    import jax.numpy as jnp

    import rudderjax as rj

    target = jnp.asarray(np.asarray(F_Y) * 1.01, args_j[0].dtype)

    def loss(c):
        o = rj.evaluate(ship, c, *args_j)
        return jnp.sum((o.F_Y - target) ** 2) + jnp.sum(o.F_Q**2) + jnp.sum(o.F_X**2)

    lossj = jax.jit(loss)
    gradj = jax.jit(jax.grad(loss))
    jax.block_until_ready(lossj(c))
    jax.block_until_ready(gradj(c))
    return best_of(lambda: jax.block_until_ready(lossj(c))), best_of(lambda: jax.block_until_ready(gradj(c)))


def _report(res):
    print(json.dumps(res, indent=1))
    print(
        f"\nforce map {res['map_points_per_s']:.3g} pt/s | {res['speedup_vs_numpy']:.1f}x NumPy (target >= 10) | "
        f"{res['speedup_vs_scalar_loop_numpy']:.0f}x scalar loop with NumPy scalars, as shipmmg (target >= 1000) | "
        f"{res['speedup_vs_scalar_loop_math']:.0f}x scalar loop with math | "
        f"per point: one-program evaluate {res['evaluate_points_per_s']:.3g} pt/s "
        f"({res['evaluate_speedup_vs_numpy']:.1f}x NumPy), "
        f"evaluate_staged {res['evaluate_staged_points_per_s']:.3g} pt/s | map first call {res['map_first_call_s']:.2f} s | "
        f"gradient {res['gradient_over_forward']:.2f}x forward "
        f"(target <= 4) | compile {res['compile_s']:.2f} s"
    )
    if "peak_rss_GiB_1e8" in res:
        print(f"10^8-point chunked map: {res['time_1e8_s']:.0f} s, peak RSS {res['peak_rss_GiB_1e8']:.2f} GiB (target < 2)")


_CHILD = r"""
import sys, time, json, jax
jax.config.update("jax_enable_x64", sys.argv[2] == "0")
import numpy as np, rudderjax as rj
from rudderjax.forcemap import force_map
ship = rj.load_ship("kcs")
t = time.perf_counter()
ds = force_map(ship, delta=np.linspace(-35, 35, 500), eps_star=np.linspace(-180, 180, 1000), beta=np.linspace(-180, 180, 200),
               out=sys.argv[1], outputs=("F_X", "F_Y", "F_Q"), progress=True)
n = ds.F_Y.size
ds.close()
# VmHWM is the peak resident set of this process image (ru_maxrss would also count the parent's
# footprint, which a child started by fork inherits across exec)
hwm_kb = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(json.dumps({"n": n, "t": time.perf_counter() - t, "rss": hwm_kb}))
"""


def _chunked_1e8(x32):
    with tempfile.TemporaryDirectory() as tmp:
        p = subprocess.run(
            [sys.executable, "-c", _CHILD, str(Path(tmp) / "map.nc"), "1" if x32 else "0"],
            capture_output=True,
            text=True,
            check=True,
        )
    r = json.loads(p.stdout.strip().splitlines()[-1])
    return {"points_1e8": r["n"], "time_1e8_s": r["t"], "peak_rss_GiB_1e8": r["rss"] / 2**20}


if __name__ == "__main__":
    main()
