"""Manoeuvring benchmark: the targets of docs/validation.md ("Targets, measured"), measured.

    python benchmarks/bench_manoeuvre.py            # everything (about 15 minutes on 2 cores with diffrax)
    python benchmarks/bench_manoeuvre.py --quick    # skip the MARIN comparison and the diffrax section
    python benchmarks/bench_manoeuvre.py --marin    # the MARIN comparison and its variants only

Prints (full-scale KVLCC2 unless said):

1. the steady straight run: largest relative change of u over 100 s;
2. the MMG components against the independent NumPy transcription of tests/test_manoeuvring.py
   (scipy RK45, rtol 1e-10): overshoots [deg] and turning figures [%], both sides;
3. the four-quadrant and the MMG rudder against the MARIN free-running tests of SIMMAN 2008
   (:data:`MARIN`, read from the records as documented in docs/guides/manoeuvring.md), and the same
   comparison under the approach and definition variants of :func:`marin_variants` (model scale, the
   records' propeller rate, the ship self-propulsion point, x'_P, the records' neutral rudder angle and
   rudder rate), which explain part of the misses but are not applied (see the guide);
4. times after compilation: a 600 s 35 deg turning circle (at the default step and at 0.1 s), a batch of
   100 zigzags in one vmapped call (against 100 single calls), and, when diffrax is importable, the same
   turning circle and a reverse-mode gradient through it with diffrax (Tsit5, adaptive) for the
   integrator decision.

Wall-clock times are measurements of this machine, never test assertions.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import rudderjax.manoeuvring as mv  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_manoeuvring import NumpyMMG  # noqa: E402

# MARIN free-running model tests of the KVLCC2 (SIMMAN 2008; L_pp 7 m, full-scale values), read from the
# records MARIN_FREE_KVLCC2_{tc_35,tc_-35,zz_10,zz_-10,zz_20,zz_-20}_m.dat: heading change relative to
# the record's first heading; advance and transfer from the position at the rudder execute along and
# across the original course; "port" = the records with a positive first rudder angle (ISO sign: the
# heading decreases). See docs/guides/manoeuvring.md, "What the model is compared against".
MARIN = {
    "port": {"advance_m": 967.0, "tactical_diameter_m": 981.0, "zz10": (9.4, 15.1), "zz20": (15.6, 12.8)},
    "starboard": {"advance_m": 1009.0, "tactical_diameter_m": 1071.0, "zz10": (8.0, 22.1), "zz20": (12.8, 15.9)},
}
# What the same records say about the test condition (read from their columns: time, x, y, heel, heading,
# u, v, heel rate, yaw rate, rudder angle, propeller rate; full-scale units): 91.5 rpm (full-scale
# equivalent, 619 rpm for the 7 m model) at 7.97 m/s during the approach of every run; a neutral rudder
# angle of -0.82 deg (ISO sign = this package's: the model needs 0.82 deg of starboard rudder to run
# straight); the rudder put over from there to about +-9.9 deg at 2.3-2.4 deg/s.
MARIN_RPM = 91.5
MARIN_NEUTRAL_DEG = -0.82
# The ship self-propulsion point of the MMG set (ITTC 1978): R'_0 less the friction difference between the
# 7 m model and the ship at 15.5 kn, S (C_F,model - C_F,ship - Delta C_F) / (L_pp d), with the ITTC-1957
# line, the roughness allowance Delta C_F = (105 (k_s/L)^(1/3) - 0.64) 1e-3 (k_s 150 um), wetted surface
# S 27 194 m^2 (the SIMMAN particulars as we have them, not checked here), nu 1.1386e-6 (fresh) and
# 1.1883e-6 m^2/s (sea, 15 deg C).
WETTED_SURFACE_M2 = 27194.0
ROUGHNESS_M = 150e-6
TARGETS = {"turning_pct": 5.0, "zz20_deg": 2.5, "zz10_first_deg": 3.0, "zz10_second_deg": 6.0}


def _timed(f, repeat=3):
    f()
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(f())
        best = min(best, time.perf_counter() - t0)
    return best


def straight_run(ship):
    r = mv.turning_circle(ship, 0.0, duration=100.0)
    u = r.trajectory.u
    print(f"1. straight run, 100 s: max |u/U0 - 1| = {np.max(np.abs(u / float(ship.U0) - 1)):.1e} (target 1e-6)")


def against_numpy(ship):
    ref = NumpyMMG(ship)
    n = float(mv.approach_rate(ship, rudder=ship.mmg_rudder, propeller=ship.mmg_thrust))
    tau, U0 = ship.time_scale, float(ship.U0)
    print("2. MMG components against the NumPy transcription (starboard first; target 0.2 deg, 1 %)")
    for angle in (10.0, 20.0):
        z = mv.zigzag(ship, angle, n=n, rudder=ship.mmg_rudder, propeller=ship.mmg_thrust).metrics["overshoot_deg"][:2]
        r = ref.zigzag(angle, angle, n, U0, 15 * tau)
        diff = np.round(np.subtract(z, r), 4)
        print(f"   {angle:g}/{angle:g}: model {np.round(z, 3)}, NumPy {np.round(r, 3)}, diff {diff} deg")
    t = mv.turning_circle(ship, 35.0, n=n, rudder=ship.mmg_rudder, propeller=ship.mmg_thrust).metrics
    a, td = ref.turning(35.0, n, U0, 25 * tau)
    ea, et = 100 * (t["advance_m"] / a - 1), 100 * (t["tactical_diameter_m"] / abs(td) - 1)
    print(
        f"   35 deg: advance {t['advance_m']:.2f} vs {a:.2f} m ({ea:+.4f} %), "
        f"tactical diameter {t['tactical_diameter_m']:.2f} vs {abs(td):.2f} m ({et:+.4f} %)"
    )


def _components(ship, name):
    """The rudder and the thrust model by name: "four-quadrant" (this package's) or "mmg" (the ship's MMG ones)."""
    if name == "mmg":
        return dict(rudder=ship.mmg_rudder, propeller=ship.mmg_thrust)
    return dict(rudder=mv.FourQuadrantRudder(), propeller=mv.FourQuadrantThrust())


def against_marin(ship):
    print("3. against the MARIN free-running tests (SIMMAN 2008); targets: turning 5 %, 20/20 2.5 deg, 10/10 3 / 6 deg")
    rows = {}
    for rudder in ("four-quadrant", "mmg"):
        n = float(mv.approach_rate(ship, **_components(ship, rudder)))
        for side, ref in MARIN.items():
            t = mv.turning_circle(ship, 35.0, first=side, n=n, **_components(ship, rudder)).metrics
            z10 = mv.zigzag(ship, 10.0, first=side, n=n, **_components(ship, rudder)).metrics["overshoot_deg"][:2]
            z20 = mv.zigzag(ship, 20.0, first=side, n=n, **_components(ship, rudder)).metrics["overshoot_deg"][:2]
            e = {
                "advance": 100 * (t["advance_m"] / ref["advance_m"] - 1),
                "tactical": 100 * (t["tactical_diameter_m"] / ref["tactical_diameter_m"] - 1),
                "zz10": np.subtract(z10, ref["zz10"]),
                "zz20": np.subtract(z20, ref["zz20"]),
            }
            rows[(rudder, side)] = e
            ok = (
                abs(e["advance"]) <= 5
                and abs(e["tactical"]) <= 5
                and np.all(np.abs(e["zz20"]) <= 2.5)
                and abs(e["zz10"][0]) <= 3
                and abs(e["zz10"][1]) <= 6
            )
            print(
                f"   {rudder:13s} {side:9s} advance {t['advance_m']:.0f} m ({e['advance']:+.1f} %), "
                f"TD {t['tactical_diameter_m']:.0f} m ({e['tactical']:+.1f} %), "
                f"10/10 {np.round(z10, 1)} ({np.round(e['zz10'], 1)}), 20/20 {np.round(z20, 1)} "
                f"({np.round(e['zz20'], 1)}) {'all within' if ok else 'NOT all within'}"
            )
    for side in MARIN:
        a, b = rows[("four-quadrant", side)], rows[("mmg", side)]
        worse = (
            [abs(a[k]) - abs(b[k]) for k in ("advance", "tactical")],
            np.abs(np.r_[a["zz10"], a["zz20"]]) - np.abs(np.r_[b["zz10"], b["zz20"]]),
        )
        turning, overshoots = np.round(worse[0], 2), np.round(worse[1], 2)
        print(f"   {side}: four-quadrant minus MMG |error|: turning {turning} %, overshoots {overshoots} deg")
    marin_variants(ship)


def _ittc57(Re):
    return 0.075 / (math.log10(Re) - 2.0) ** 2


def ship_point_R0_reduction(ship, scale=45.7, *, roughness=True):
    """Delta R'_0 of the ship self-propulsion point at the approach (ITTC 1978, see :data:`ROUGHNESS_M`):
    S (C_F,model - C_F,ship - Delta C_F) / (L_pp d); ``roughness=False`` leaves Delta C_F out."""
    L, d, U = float(ship.ship.L_pp), float(ship.ship.T), float(ship.U0)
    Re_ship = U * L / 1.1883e-6
    Re_model = (U / math.sqrt(scale)) * (L / scale) / 1.1386e-6
    dCF = (105.0 * (ROUGHNESS_M / L) ** (1.0 / 3.0) - 0.64) * 1e-3 if roughness else 0.0
    return WETTED_SURFACE_M2 * (_ittc57(Re_model) - _ittc57(Re_ship) - dCF) / (L * d)


def _marin_row(ship, rudder, *, n=None, offset_deg=0.0, scale=1.0):
    """Advance, tactical diameter [full-scale m] and the first two 10/10 and 20/20 overshoots, both sides."""
    if n is None:
        n = float(mv.approach_rate(ship, **_components(ship, rudder)))
    kw = dict(n=n, **_components(ship, rudder))
    row = {"rpm": n * 60.0 / math.sqrt(scale)}
    for side in MARIN:
        t = mv.turning_circle(ship, 35.0, first=side, **kw).metrics
        row[side] = {
            "advance_m": scale * t["advance_m"],
            "tactical_diameter_m": scale * t["tactical_diameter_m"],
            "zz10": mv.zigzag(ship, 10.0, first=side, offset_deg=offset_deg, **kw).metrics["overshoot_deg"][:2],
            "zz20": mv.zigzag(ship, 20.0, first=side, offset_deg=offset_deg, **kw).metrics["overshoot_deg"][:2],
        }
    return row


def _errors(row):
    """Errors against MARIN: turning [%], overshoots [deg], and the misses of the targets."""
    out, misses = {}, []
    for side, ref in MARIN.items():
        s = row[side]
        e = {
            "advance": 100 * (s["advance_m"] / ref["advance_m"] - 1),
            "tactical": 100 * (s["tactical_diameter_m"] / ref["tactical_diameter_m"] - 1),
            "zz10": np.subtract(s["zz10"], ref["zz10"]),
            "zz20": np.subtract(s["zz20"], ref["zz20"]),
        }
        out[side] = e
        for name, value, limit in (
            ("advance", e["advance"], 5.0),
            ("TD", e["tactical"], 5.0),
            ("10/10 1st", e["zz10"][0], 3.0),
            ("10/10 2nd", e["zz10"][1], 6.0),
            ("20/20 1st", e["zz20"][0], 2.5),
            ("20/20 2nd", e["zz20"][1], 2.5),
        ):
            if abs(value) > limit:
                misses.append(f"{side[0]} {name} {value:+.1f}")
    return out, misses


def marin_variants(ship):
    """The MARIN comparison under approach and definition variants (none is applied to the defaults):

    * model scale: ``kvlcc2-model`` at its solved rate (the model self-propulsion point of the MMG set;
      figures scaled by 45.7), as Yasukawa & Yoshimura compared their simulations with the model tests;
    * the records' propeller rate, 91.5 rpm, with R'_0 unchanged (no longer a steady approach: the ship
      slows down at 15.5 kn);
    * the ship self-propulsion point: R'_0 less the ITTC-1978 friction difference (:func:`ship_point_R0_reduction`),
      the rate solved (91.3 rpm, against the records' 91.5; 89.7 rpm without the roughness allowance);
    * x'_P -0.65 and -0.69 (the other values of the copies);
    * zigzags about the records' neutral rudder angle (offset +0.82 deg), at the default approach and at the
      ship point;
    * the rudder rate of the records, 2.37 deg/s (default 2.32).
    """
    print("   variants (not applied; the misses of the targets listed, p/s = port/starboard first):")
    R0_cut = ship_point_R0_reduction(ship)
    ship_point = eqx.tree_at(lambda s: s.hull.R0, ship, ship.hull.R0 - R0_cut)
    model = mv.load_manoeuvring_ship("kvlcc2-model")
    variants = [
        ("model scale, its solved rate", dict(ship=model, scale=45.7)),
        (f"{MARIN_RPM} rpm (records), R'_0 unchanged", dict(n=MARIN_RPM / 60.0)),
        (f"ship point, R'_0 {float(ship_point.hull.R0):.4f}", dict(ship=ship_point)),
        ("x'_P -0.65", dict(ship=eqx.tree_at(lambda s: s.propeller.x_P, ship, ship.propeller.x_P * 0 - 0.65))),
        ("x'_P -0.69", dict(ship=eqx.tree_at(lambda s: s.propeller.x_P, ship, ship.propeller.x_P * 0 - 0.69))),
        ("neutral rudder -0.82 deg", dict(offset_deg=-MARIN_NEUTRAL_DEG)),
        ("ship point + neutral rudder", dict(ship=ship_point, offset_deg=-MARIN_NEUTRAL_DEG)),
        ("rudder rate 2.37 deg/s", dict(ship=eqx.tree_at(lambda s: s.max_rate, ship, ship.max_rate * 0 + math.radians(2.37)))),
    ]
    for rudder in ("four-quadrant", "mmg"):
        for label, kw in variants:
            kw = dict(kw)
            row = _marin_row(kw.pop("ship", ship), rudder, **kw)
            e, misses = _errors(row)
            cells = " | ".join(
                f"{side[0]} AD {row[side]['advance_m']:.0f} ({e[side]['advance']:+.1f}%) "
                f"TD {row[side]['tactical_diameter_m']:.0f} ({e[side]['tactical']:+.1f}%) "
                f"10/10 {np.round(row[side]['zz10'], 1)} 20/20 {np.round(row[side]['zz20'], 1)}"
                for side in MARIN
            )
            print(f"   {rudder:13s} {label:30s} {row['rpm']:5.1f} rpm: {cells}; misses: {', '.join(misses) or 'none'}")


def timings(ship, *, with_diffrax=True):
    n = float(mv.approach_rate(ship))
    dt = mv.default_dt(ship)
    steps = int(round(600.0 / dt))
    turn = mv.Manoeuvre.table([0.0, 1.0], [-math.radians(35.0)] * 2, [0.0, 1.0], [n, n])
    for d, k in ((dt, steps), (0.1, 6000)):
        run = lambda d=d, k=k: mv.simulate(ship, turn, dt=d, n_steps=k).x  # noqa: E731
        t0 = time.perf_counter()
        jax.block_until_ready(run())
        compile_s = time.perf_counter() - t0
        print(
            f"4. 600 s 35 deg turning, {k} RK4 steps of {d:.3g} s, four-quadrant rudder: {_timed(run):.3f} s after "
            f"compiling ({compile_s:.1f} s)"
        )
    amplitudes = jnp.deg2rad(jnp.linspace(5.0, 35.0, 100))
    batch = jax.vmap(lambda a: mv.Manoeuvre.make_zigzag(a, a, -1.0, n))(amplitudes)
    k = steps + 2 * mv.N_REVERSALS
    vrun = jax.jit(jax.vmap(lambda m: mv.simulate(ship, m, dt=dt, n_steps=k).psi))
    t0 = time.perf_counter()
    jax.block_until_ready(vrun(batch))
    compile_s = time.perf_counter() - t0
    t_batch = _timed(lambda: vrun(batch), repeat=2)
    one = lambda: mv.simulate(ship, mv.Manoeuvre.make_zigzag(amplitudes[3], amplitudes[3], -1.0, n), dt=dt, n_steps=k).psi  # noqa: E731
    t_one = _timed(one)
    print(
        f"   100 zigzags (5-35 deg, 600 s each) in one vmapped call: {t_batch:.2f} s after compiling ({compile_s:.1f} s); "
        f"one zigzag {t_one:.3f} s, so 100 single calls ~{100 * t_one:.1f} s"
    )
    np.testing.assert_allclose(vrun(batch)[3], one(), rtol=1e-9, atol=1e-12)
    if with_diffrax:
        _diffrax(ship, n)


def _diffrax(ship, n):
    try:
        import diffrax
    except ImportError:
        print("   diffrax not importable: integrator comparison skipped (pip install diffrax to run it)")
        return
    import equinox as eqx

    from rudderjax.manoeuvring.control import servo_rate
    from rudderjax.manoeuvring.integrate import SERVO_BAND

    order = -math.radians(35.0)

    def field(t, y, ship):  # the ship is an argument (traced), as in mv.simulate, not constants folded in
        f = mv.ship_forces(ship, y[3], y[4], y[5], n, y[6])
        du, dv, dr = mv.accelerations(ship, f.X, f.Y, f.N, y[3], y[4], y[5])
        c, s = jnp.cos(y[2]), jnp.sin(y[2])
        return jnp.stack(
            [y[3] * c - y[4] * s, y[3] * s + y[4] * c, y[5], du, dv, dr, servo_rate(order, y[6], ship.max_rate, SERVO_BAND)]
        )

    y0 = jnp.array([0.0, 0.0, 0.0, float(ship.U0), 0.0, 0.0, 0.0])
    ts = jnp.linspace(0.0, 600.0, 601)

    def solve(ship, rtol, adjoint=None):
        adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
        controller = diffrax.PIDController(rtol=rtol, atol=1e-9 * rtol / 1e-6)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(field),
            diffrax.Tsit5(),
            0.0,
            600.0,
            0.5,
            y0,
            args=ship,
            saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=controller,
            max_steps=4096,
            adjoint=adjoint,
        )
        return sol.ys, sol.stats["num_steps"]

    solve_jit = jax.jit(solve)
    turn = mv.Manoeuvre.table([0.0, 1.0], [order] * 2, [0.0, 1.0], [n, n])
    ref = mv.simulate(ship, turn, dt=0.01, n_steps=60000, save_every=100)
    print("   integrator decision (the same 35 deg turning circle, servo rudder; position error against RK4 at 0.01 s):")
    for rtol in (1e-4, 1e-6, 1e-8):
        t0 = time.perf_counter()
        ys, steps = solve_jit(ship, rtol)
        jax.block_until_ready(ys)
        first = time.perf_counter() - t0
        err = float(jnp.max(jnp.hypot(ys[:, 0] - ref.x, ys[:, 1] - ref.y)))
        print(
            f"   diffrax Tsit5 rtol {rtol:g}: {int(steps)} steps, {_timed(lambda r=rtol: solve_jit(ship, r)[0]):.3f} s after "
            f"compiling ({first:.1f} s), max position error {err:.3g} m"
        )
    for dt in (mv.default_dt(ship), 0.1):
        k, every = int(round(600 / dt)), max(1, int(round(1 / dt)))
        run = mv.simulate(ship, turn, dt=dt, n_steps=k, save_every=every)
        err = float(jnp.max(jnp.hypot(run.x - np.interp(run.t, ref.t, ref.x), run.y - np.interp(run.t, ref.t, ref.y))))
        t = _timed(lambda d=dt, k=k, e=every: mv.simulate(ship, turn, dt=d, n_steps=k, save_every=e).x)
        print(f"   RK4 scan dt {dt:.3g} s: {k} steps, {t:.3f} s, max position error {err:.3g} m")

    # the gradient of the final position with respect to N_r, through each integrator, reverse and forward mode
    def moved(theta):
        return eqx.tree_at(lambda m: m.hull.N_r, ship, theta)

    theta = jnp.asarray(float(ship.hull.N_r))
    dt = mv.default_dt(ship)
    rk4 = lambda th: mv.simulate(moved(th), turn, dt=dt, n_steps=int(round(600 / dt))).y[-1]  # noqa: E731
    grads = {
        "reverse mode, diffrax Tsit5 rtol 1e-6 (RecursiveCheckpointAdjoint)": jax.grad(
            lambda th: solve(moved(th), 1e-6)[0][-1, 1]
        ),
        f"reverse mode, RK4 scan dt {dt:.3g} s": jax.grad(rk4),
        "forward mode, diffrax Tsit5 rtol 1e-6 (ForwardMode)": jax.jacfwd(
            lambda th: solve(moved(th), 1e-6, diffrax.ForwardMode())[0][-1, 1]
        ),
        f"forward mode, RK4 scan dt {dt:.3g} s": jax.jacfwd(rk4),
    }
    for name, g in grads.items():
        g = jax.jit(g)
        t0 = time.perf_counter()
        value = float(g(theta))
        first = time.perf_counter() - t0
        print(
            f"   d y(600 s) / d N'_r, {name}: {value:.6g} m, {_timed(lambda g=g: g(theta)):.3f} s after compiling ({first:.1f} s)"
        )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="skip the MARIN comparison and the diffrax section")
    p.add_argument("--marin", action="store_true", help="the MARIN comparison and its variants only (about 2 minutes on 2 cores)")
    args = p.parse_args(argv)
    ship = mv.load_manoeuvring_ship("kvlcc2")
    if args.marin:
        against_marin(ship)
        return
    straight_run(ship)
    against_numpy(ship)
    if not args.quick:
        against_marin(ship)
    timings(ship, with_diffrax=not args.quick)


if __name__ == "__main__":
    main()
