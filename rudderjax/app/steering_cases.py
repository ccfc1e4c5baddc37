"""The steering cases of sec. 5.3.3 run by ``rudderjax steer``: the KCS zigzag (Fig. 19a), the oil loss
(Fig. 19b), the IMO check and scenario files; their ``result.json``, ``timeseries.csv`` and figures.

The physics is :mod:`rudderjax.steering`; this module chooses the cases' numbers, writes the files and
draws the figures (each ``plot_*`` returns a :class:`matplotlib.figure.Figure`; :func:`steer_case`
saves it). Degrees here, at the edge, and torques in kN m for a full-scale ship, N m for a model
(L_pp < 20 m; the unit is in every key and column name); radians and SI in the library. The gear is
the ship's (:func:`rudderjax.steering.ship_gear`): ``result.json`` records where it comes from
(``gear_source``) and every parameter used (``gear``).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import as_real
from ..io import InputError, read_text
from ..model import evaluate, select_coefficients
from ..ship import load_ship
from ..steering import (
    IMOResult,
    RudderOrder,
    ShipMotion,
    SteeringGear,
    SteeringRun,
    full_speed_condition,
    gear_record,
    gear_source,
    imo_check,
    min_passing_torque,
    oil_loss,
    ship_gear,
    simulate,
    step_order,
    torque_free_angles,
    zigzag_order,
)
from .steering_scenario import build_scenario, read_scenario

__all__ = ["steer_case", "plot_zigzag", "plot_oil_loss", "plot_imo", "plot_scenario"]


def _to_deg(x):
    return np.rad2deg(np.asarray(x))


def _json_float(x):
    x = float(x)
    return x if math.isfinite(x) else None


def torque_unit(ship) -> tuple[str, float]:
    """The torque unit of a ship's outputs: ("kNm", 1e3) at full scale, ("Nm", 1.0) for a model (L_pp < 20 m)."""
    return ("kNm", 1e3) if float(ship.L_pp) >= 20.0 else ("Nm", 1.0)


def _max_rate_deg(run) -> float:
    """The largest |rate| of a run [deg/s]."""
    return float(np.rad2deg(np.max(np.abs(np.asarray(run.rate)))))


def _header(ship, gear: SteeringGear, case: str) -> dict:
    """The keys every result.json starts with: the case, the ship, where its gear comes from, the gear."""
    unit = torque_unit(ship)
    return {
        "case": case,
        "ship": ship.name,
        "gear_source": gear_source(ship),
        "torque_unit": unit[0].replace("Nm", "N m"),
        "gear": gear_record(gear, ship, torque_unit=unit),
    }


# -------------------------------------------------------------------------------------------- files


def _write_csv(path: Path, columns: dict):
    names = list(columns)
    rows = zip(*(np.asarray(columns[k]) for k in names))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in rows:
            w.writerow([f"{float(x):.8g}" for x in row])


def _run_columns(run: SteeringRun, unit: tuple[str, float], prefix="") -> dict:
    name, per = unit
    return {
        f"{prefix}delta_deg": _to_deg(run.delta),
        f"{prefix}rate_deg_s": _to_deg(run.rate),
        f"{prefix}delta_order_deg": _to_deg(run.delta_order),
        f"{prefix}Q_SG_{name}": np.asarray(run.Q_SG) / per,
        f"{prefix}F_Q_{name}": np.asarray(run.F_Q) / per,
    }


def _save(fig, path: Path):
    # the figures are built with matplotlib.figure.Figure, outside pyplot: there is no window to close
    fig.savefig(path, dpi=110)


# ------------------------------------------------------------------------------------------ figures


def _figure(nrows=1, ncols=1, size=(8.0, 4.5)):
    from matplotlib.figure import Figure  # no pyplot: no global backend state

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def plot_zigzag(runs: list[SteeringRun], torques, *, title: str, unit=("kNm", 1e3)):
    """Rudder angle [deg] against time for one run per Q_SG,max in ``torques`` [N m], with the order;
    ``unit`` = (name, N m per unit) of the legend."""
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(np.asarray(runs[0].t), _to_deg(runs[0].delta_order), "k--", lw=1, label="ordered")
    for Q, run in zip(torques, runs):
        ax.plot(np.asarray(run.t), _to_deg(run.delta), label=f"Q_SG,max = {Q / unit[1]:.4g} {unit[0]}")
    ax.set(xlabel="t [s]", ylabel="rudder angle [deg]", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def plot_oil_loss(run: SteeringRun, *, t_fail, zeros, match, delta_deg, F_Q, ship_name: str, paper=None, unit=("kNm", 1e3)):
    """The free-running rudder (5.10) after the oil loss at ``t_fail`` [s] (and, given ``paper``, the run
    without damping), and F_Q(delta) [N m] with its zeros; ``unit`` = (name, N m per unit) of the axis."""
    fig, ax = _figure(1, 2, size=(11.0, 4.2))
    ax[0, 0].plot(run.t, _to_deg(run.delta), label="rudder angle (damped)")
    if paper is not None:
        ax[0, 0].plot(paper.t, _to_deg(paper.delta), lw=0.8, label="damping 'paper' ((5.10) exactly)")
    ax[0, 0].axvline(t_fail, color="r", lw=1, ls=":", label="oil pressure lost")
    if match is not None:
        ax[0, 0].axhline(match["delta_deg"], color="k", lw=1, ls="--", label="stable zero of F_Q")
    ax[0, 0].set(xlabel="t [s]", ylabel="delta [deg]", title=f"{ship_name}: free-running rudder (5.10)")
    ax[0, 1].plot(delta_deg, np.asarray(F_Q) / unit[1])
    ax[0, 1].axhline(0.0, color="k", lw=0.8)
    for z in zeros:
        if abs(z["delta_deg"]) <= 60:
            ax[0, 1].plot(z["delta_deg"], 0.0, "o" if z["stable"] else "x", color="k")
    ax[0, 1].set(xlabel="delta [deg]", ylabel=f"F_Q [{unit[0]}]", title="F_Q(delta): o stable, x unstable zero")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    ax[0, 0].legend()
    return fig


def plot_imo(traces: list[tuple[str, IMOResult, IMOResult | None]], *, Q_max, title: str, unit=("kNm", 1e3)):
    """The first side's IMO run per gear at ``Q_max`` [N m] and, where one passes, at the least passing torque."""
    fig, ax = _figure()
    ax = ax[0, 0]
    for name, res, at_min in traces:
        (line,) = ax.plot(np.asarray(res.t)[0], _to_deg(res.delta)[0], label=f"{name}, {Q_max / unit[1]:.4g} {unit[0]}")
        if at_min is not None:
            ax.plot(
                np.asarray(at_min.t)[0], _to_deg(at_min.delta)[0], "--", color=line.get_color(), label=f"{name}, least passing"
            )
    ax.axhline(-30.0, color="k", lw=0.8, ls=":")
    ax.axvline(28.0, color="k", lw=0.8, ls=":")
    ax.set(xlabel="t [s]", ylabel="delta [deg]", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def plot_scenario(run: SteeringRun, *, title: str):
    """Rudder angle and ordered angle [deg] against time."""
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(run.t, _to_deg(run.delta), label="rudder angle")
    ax.plot(run.t, _to_deg(run.delta_order), "k--", lw=1, label="ordered")
    ax.set(xlabel="t [s]", ylabel="delta [deg]", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


# -------------------------------------------------------------------------------------------- cases


def _zigzag_metrics(run: SteeringRun, order: RudderOrder, gear: SteeringGear) -> dict:
    """Per ordered angle: time to get within 0.1 deg of it, the lag behind a pure rate limit, the overshoot."""
    t, d = np.asarray(run.t), _to_deg(run.delta)
    switches, targets = np.asarray(order.t[1:]), _to_deg(order.delta[1:])
    steps = np.abs(np.diff(_to_deg(order.delta)))
    rate = float(_to_deg(gear.max_rate))
    reach, lag, overshoot, error_at_end = [], [], [], []
    for i, (ts, target) in enumerate(zip(switches, targets)):
        te = switches[i + 1] if i + 1 < len(switches) else t[-1]
        sel = (t >= ts) & (t <= te)
        ti, di = t[sel], d[sel]
        sign = np.sign(target - di[0])
        hit = np.nonzero(sign * (di - target) >= -0.1)[0]
        tr = float(ti[hit[0]] - ts) if hit.size else None
        reach.append(tr)
        lag.append(None if tr is None else tr - float(steps[i]) / rate)
        overshoot.append(max(0.0, float(np.max(sign * (di - target)))))
        before_next = ti <= te - 5.0 * float(order.ramp)  # before the next (smooth) order starts to act
        error_at_end.append(float(di[before_next][-1] - target) if before_next.any() else None)
    return {
        "ordered_deg": [float(x) for x in targets],
        "time_to_order_s": reach,
        "lag_vs_rate_limit_s": lag,
        "overshoot_deg": overshoot,
        "error_at_next_order_deg": error_at_end,
        "max_delta_deg": float(d.max()),
        "min_delta_deg": float(d.min()),
    }


def _case_zigzag(ship, c, out, *, torques=None, gear=None, dt=0.01, duration=None, **zig):
    u, n = float(ship.u_ref), float(ship.n_ref)
    motion = ShipMotion.constant(u=u, n=n)
    order = zigzag_order(**zig)
    duration = float(order.t[-1]) + float(zig.get("half_period", 25.0)) if duration is None else duration
    n_steps = run_steps(duration, dt, "zigzag")
    base = ship_gear(ship, gear)
    # default: the ship's Q_SG,max and a tenth of it (1000 and 100 kNm for the KCS of Fig. 19a)
    torques = (float(base.Q_max), 0.1 * float(base.Q_max)) if torques is None else tuple(float(q) for q in torques)
    gears = jax.vmap(lambda Q: eqx.tree_at(lambda g: g.Q_max, base, Q))(as_real(torques))
    runs = jax.vmap(lambda g: simulate(ship, c, g, motion, order, dt=dt, n_steps=n_steps, save_every=10))(gears)
    each = [jax.tree_util.tree_map(lambda x, i=i: x[i], runs) for i in range(len(torques))]
    unit = torque_unit(ship)
    cols = {"t_s": np.asarray(runs.t[0])}
    result = {**_header(ship, base, "zigzag"), "u_m_s": u, "n_1_s": n, "rate_limit_deg_s": math.degrees(float(base.max_rate))}
    result["runs"] = []
    for Q, run in zip(torques, each):
        cols.update(_run_columns(run, unit, f"Q{Q / unit[1]:.4g}{unit[0]}_"))
        entry = {f"Q_max_{unit[0]}": Q / unit[1], "max_rate_deg_s": _max_rate_deg(run), **_zigzag_metrics(run, order, base)}
        result["runs"].append(entry)
    _write_csv(out / "timeseries.csv", cols)
    title = f"{ship.name}: rudder order +-10 deg ({base.gear})"
    _save(plot_zigzag(each, torques, title=title, unit=unit), out / "zigzag.png")
    return result


def _free_swing(run: SteeringRun, t_fail: float, stop_deg: float) -> dict:
    """What a free-running rudder did after ``t_fail`` [s]: its range, its time average over whole swings
    (between its first and last maximum: the paper's "average angle"), its end, whether that is a stop."""
    t, d = np.asarray(run.t), _to_deg(run.delta)
    after = t >= t_fail
    ta, da = t[after], d[after]
    peaks = np.nonzero((da[1:-1] > da[:-2]) & (da[1:-1] >= da[2:]))[0] + 1
    whole = slice(peaks[0], peaks[-1]) if peaks.size >= 2 else slice(0, da.size)
    return {
        "final_delta_deg": float(d[-1]),
        "final_rate_deg_s": float(_to_deg(run.rate[-1])),
        "ends_at_stop": bool(abs(abs(d[-1]) - stop_deg) < 1e-6 and abs(float(_to_deg(run.rate[-1]))) < 1e-6),
        "min_delta_deg": float(da.min()),
        "max_delta_deg": float(da.max()),
        "mean_delta_deg": float(da[whole].mean()),
        "swings": int(max(peaks.size - 1, 0)),
        "time_span_s": float(ta[whole][-1] - ta[whole][0]) if da[whole].size else 0.0,
        "max_rate_deg_s": _max_rate_deg(run),
    }


def _case_oil_loss(ship, c, out, *, delta_start_deg=-10.0, t_fail=5.0, duration=60.0, gear=None, **numerics):
    dt, save_every = numerics.pop("dt", 0.01), numerics.pop("save_every", 10)
    if numerics:
        raise TypeError(f"oil-loss: unknown option(s) {sorted(numerics)}")
    u, n = float(ship.u_ref), float(ship.n_ref)
    motion = ShipMotion.constant(u=u, n=n)
    g, g_paper = ship_gear(ship, gear), ship_gear(ship, gear, damping_model="paper")
    order = step_order(delta_start_deg, initial_deg=delta_start_deg)
    n_steps = run_steps(duration, dt, "oil-loss")
    # the ship's gear and the same without damping ((5.10) exactly), in one batch
    runs = jax.vmap(
        lambda gg: simulate(
            ship,
            c,
            gg,
            motion,
            order,
            oil_loss(t_fail),
            delta0=math.radians(delta_start_deg),
            dt=dt,
            n_steps=n_steps,
            save_every=save_every,
        )
    )(jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), g, g_paper))
    run, paper = (jax.tree_util.tree_map(lambda x, i=i: x[i], runs) for i in range(2))
    stop = math.degrees(float(g.stop))
    damped = _free_swing(run, t_fail, stop)
    zeros = torque_free_angles(ship, c, u=u, n=n, delta_min_deg=-stop, delta_max_deg=stop)
    stable = [z for z in zeros if z["stable"]]
    final = damped["final_delta_deg"]
    match = min(stable, key=lambda z: abs(z["delta_deg"] - final)) if stable else None
    unit = torque_unit(ship)
    result = {
        **_header(ship, g, "oil-loss"),
        "u_m_s": u,
        "n_1_s": n,
        "delta_start_deg": delta_start_deg,
        "t_fail_s": t_fail,
        **damped,
        "torque_free_delta_deg": None if match is None else match["delta_deg"],
        f"torque_free_slope_{unit[0]}_per_deg": None if match is None else match["slope_Nm_per_deg"] / unit[1],
        "F_Q_zeros": zeros,
        "paper": _free_swing(paper, t_fail, stop),
    }
    cols = {"t_s": np.asarray(run.t), **_run_columns(run, unit)}
    cols.update({"paper_delta_deg": _to_deg(paper.delta), "paper_rate_deg_s": _to_deg(paper.rate)})
    _write_csv(out / "timeseries.csv", cols)
    dd = np.linspace(-60.0, 60.0, 1201)
    fq = np.asarray(evaluate(ship, c, u, 0.0, 0.0, n, jnp.deg2rad(dd)).F_Q)
    fig = plot_oil_loss(
        run, t_fail=t_fail, zeros=zeros, match=match, delta_deg=dd, F_Q=fq, ship_name=ship.name, paper=paper, unit=unit
    )
    _save(fig, out / "oil_loss.png")
    return result


def _imo_gear_entry(name, res: IMOResult, mt, at_min: IMOResult | None, unit) -> dict:
    un, per = unit
    return {
        "gear": name,
        "time_35_to_30_s": _json_float(np.max(np.asarray(res.time_35_to_30))),
        "reaches_35": bool(np.all(np.asarray(res.reaches_35))),
        "passes": bool(np.all(np.asarray(res.passes))),
        "final_delta_deg": [float(x) for x in _to_deg(res.final_delta)],
        "max_rate_deg_s": _max_rate_deg(res),
        f"min_torque_{un}": _json_float(mt.Q_min / per),
        f"min_torque_bracket_{un}": [mt.bracket[0] / per, mt.bracket[1] / per],
        "time_at_min_torque_s": _json_float(mt.time_at_Q_min),
        "max_rate_at_min_torque_deg_s": None if at_min is None else _max_rate_deg(at_min),
        f"dtime_dQ_s_per_{un}": _json_float(mt.dtime_dQ * per),
        "binding": mt.binding,
    }


def _case_imo(
    ship,
    c,
    out,
    *,
    Q_max=None,
    max_rate_deg_s=2.5,
    gears=("piston", "rotary-vane", "ram"),
    sides=(1.0, -1.0),
    dt=0.01,
    duration=40.0,
    rounds=3,
    points=12,
    rel_tol=1e-5,
):
    u, n = full_speed_condition(ship)
    kw = dict(u=u, n=n, sides=sides, dt=dt, duration=duration)
    base = ship_gear(ship)
    Q_max = float(base.Q_max) if Q_max is None else float(Q_max)  # N m; default: the ship's (1000 kNm for the KCS)
    unit = torque_unit(ship)
    # with the default rate (65 deg in 28 s) no torque passes: the rate alone takes 28 s, plus the lag
    ample = imo_check(ship, c, ship_gear(ship, "rotary-vane", Q_max=1e3 * Q_max), **kw)
    result = {
        **_header(ship, base, "imo"),
        "u_m_s": u,
        "n_1_s": n,
        f"Q_max_{unit[0]}": Q_max / unit[1],
        "max_rate_deg_s": max_rate_deg_s,
        "time_ample_torque_default_rate_s": _json_float(np.max(np.asarray(ample.time_35_to_30))),
        "gears": [],
    }
    traces = []
    for name in gears:
        g = ship_gear(ship, name, max_rate=math.radians(max_rate_deg_s), Q_max=Q_max)
        res = imo_check(ship, c, g, **kw)
        mt = min_passing_torque(ship, c, g, rounds=rounds, points=points, rel_tol=rel_tol, Q_hi=10.0 * Q_max, **kw)
        at_min = None
        if math.isfinite(mt.Q_min):
            at_min = imo_check(ship, c, eqx.tree_at(lambda x: x.Q_max, g, as_real(mt.Q_min)), **kw)
        result["gears"].append(_imo_gear_entry(name, res, mt, at_min, unit))
        traces.append((name, res, at_min))
    title = f"{ship.name}: IMO 35 -> 30 deg at {u:.2f} m/s, {n:.3f} 1/s"
    _save(plot_imo(traces, Q_max=Q_max, title=title, unit=unit), out / "imo.png")
    return result


def _case_scenario(ship, c, out, path: Path):
    """A TOML scenario (:mod:`rudderjax.app.steering_scenario`): ``timeseries.csv``, ``scenario.png``."""
    doc = _read_checked_scenario(path)
    try:
        s = build_scenario(ship, doc)
        run = simulate(ship, c, s.gear, s.motion, s.order, s.fail, delta0=s.delta0, dt=s.dt, n_steps=s.n_steps)
    except (ValueError, TypeError, KeyError) as e:
        raise InputError(f"{path}: {type(e).__name__}: {e}") from None
    _write_csv(out / "timeseries.csv", {"t_s": np.asarray(run.t), **_run_columns(run, torque_unit(ship))})
    _save(plot_scenario(run, title=f"{ship.name}: scenario {path.name}"), out / "scenario.png")
    return {
        **_header(ship, s.gear, "scenario"),
        "scenario": str(path),
        "failure": s.failure_kind,
        "final_delta_deg": float(_to_deg(run.delta[-1])),
        "max_delta_deg": float(_to_deg(run.delta).max()),
        "min_delta_deg": float(_to_deg(run.delta).min()),
        "max_rate_deg_s": _max_rate_deg(run),
    }


_CASES = {"zigzag": _case_zigzag, "oil-loss": _case_oil_loss, "imo": _case_imo}
CASES = tuple(_CASES)
MAX_STEPS = 10_000_000  # RK4 steps of one run; many more do not fit in memory (XLA then aborts the process)


def run_steps(duration, dt, where: str) -> int:
    """The RK4 steps of a run of ``duration`` [s] at ``dt`` [s]; a ValueError naming ``where`` unless both
    are finite and > 0 and the run has at most :data:`MAX_STEPS` steps."""
    for name, v in (("duration", duration), ("dt", dt)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{where}: {name} must be a finite number of seconds > 0, got {v!r}")
    n_steps = int(round(duration / dt))
    if not 1 <= n_steps <= MAX_STEPS:
        raise ValueError(f"{where}: duration / dt = {duration:g} s / {dt:g} s gives {n_steps:,} steps; 1 to {MAX_STEPS:,} fit")
    return n_steps


def _read_checked_scenario(path: Path) -> dict:
    """A scenario file read and checked, its [run] duration and dt included (InputError naming the key)."""
    read_text(path)  # a missing file, latin-1 text, NUL bytes: one line naming the file
    try:
        path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: UTF-16 text; save the scenario file as UTF-8") from None
    doc = read_scenario(path)
    rd = doc.get("run", {})
    try:
        run_steps(rd.get("duration", 60.0), rd.get("dt", 0.01), "[run]")
    except ValueError as e:
        raise InputError(f"{path}: keys 'run.duration', 'run.dt': {e}") from None
    return doc


def check_case(case) -> None:
    """An InputError naming ``--case`` unless ``case`` is a built-in case or a scenario file that reads and checks."""
    if case in _CASES:
        return
    if not str(case).endswith(".toml"):
        raise InputError(f"--case {case}: unknown case; choose {', '.join(CASES)} or a scenario .toml file")
    if not Path(case).is_file():
        raise InputError(f"--case {case}: scenario file not found")
    _read_checked_scenario(Path(case))


def steer_case(case: str, ship_name: str, out_dir, **options) -> dict:
    """Run a steering case and write ``result.json``, ``timeseries.csv`` (not for "imo") and a PNG into ``out_dir``.

    Cases (sec. 5.3.3, at ukc 100 %):

    * ``"zigzag"``: Fig. 19a, rudder order +-10 deg alternating every 25 s at the approach condition
      (the ship's reference point), with the ship's Q_SG,max and a tenth of it (1000 and 100 kNm for the
      KCS): ``zigzag.png``; per torque the measured ``max_rate_deg_s`` against ``rate_limit_deg_s``.
    * ``"oil-loss"``: Fig. 19b, the rudder held at -10 deg loses oil pressure at t = 5 s and runs free
      (5.10); ``result.json`` has ``final_delta_deg``, ``ends_at_stop``, ``torque_free_delta_deg`` (the
      stable zero of F_Q(delta) within the stops nearest the end angle), every zero of F_Q there, and
      ``paper``: the same run without damping (its range and ``mean_delta_deg``): ``oil_loss.png``.
    * ``"imo"``: the 35 -> 30 deg check at full speed (:func:`rudderjax.steering.full_speed_condition`)
      per gear type at the ship's Q_SG,max (1000 kNm for the KCS) and the least passing torque
      (:func:`rudderjax.steering.min_passing_torque`), with a gear of 2.5 deg/s (``max_rate_deg_s``; at
      65 deg in 28 s no torque passes, see ``time_ample_torque_default_rate_s``): ``imo.png``.
    * a path to a ``.toml`` scenario (or ``"scenario"`` with ``scenario=PATH``): see
      :mod:`rudderjax.app.steering_scenario` and docs/steering.md.

    Args:
        case: the case name or a scenario file.
        ship_name: a built-in ship (``"kcs-full"``) or a TOML file; its gear is :func:`rudderjax.steering.ship_gear`
            (the ``[steering]`` section, or the KCS gear Froude-scaled, as ``result.json``'s ``gear_source`` says).
        out_dir: output folder (created).
        options: keyword arguments of the case (e.g. ``t_fail=``, ``torques=``, ``dt=``, ``rounds=``).

    Returns:
        The dict written to ``result.json``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ship = load_ship(ship_name)
    c = select_coefficients(ship.coefficients)
    scenario = options.pop("scenario", None)
    if case == "scenario" or str(case).endswith(".toml"):
        result = _case_scenario(ship, c, out, Path(scenario if scenario is not None else case))
    elif case in _CASES:
        result = _CASES[case](ship, c, out, **options)
    else:
        raise ValueError(f"unknown steering case {case!r} (zigzag, oil-loss, imo or a .toml scenario)")
    (out / "result.json").write_text(json.dumps(result, indent=2))
    return result
