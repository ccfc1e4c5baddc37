"""The steering cases of sec. 5.3.3 run by ``rudderjax steer``: the KCS zigzag (Fig. 19a), the oil loss
(Fig. 19b), the IMO check and scenario files; their ``result.json``, ``timeseries.csv`` and figures.

The physics is :mod:`rudderjax.steering`; this module chooses the cases' numbers, writes the files and
draws the figures (each ``plot_*`` returns a :class:`matplotlib.figure.Figure`; :func:`steer_case`
saves it). Degrees and kNm here, at the edge; radians and SI in the library.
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

from ..io import InputError
from ..model import evaluate, select_coefficients
from ..ship import load_ship
from ..steering import (
    IMOResult,
    RudderOrder,
    ShipMotion,
    SteeringGear,
    SteeringRun,
    default_gear,
    full_speed_condition,
    imo_check,
    min_passing_torque,
    oil_loss,
    simulate,
    step_order,
    torque_free_angles,
    zigzag_order,
)
from .steering_scenario import build_scenario, read_scenario

__all__ = ["steer_case", "plot_zigzag", "plot_oil_loss", "plot_imo", "plot_scenario"]


def _real(x):
    return jnp.asarray(x, dtype=jnp.result_type(float))


def _to_deg(x):
    return np.rad2deg(np.asarray(x))


def _json_float(x):
    x = float(x)
    return x if math.isfinite(x) else None


# -------------------------------------------------------------------------------------------- files


def _write_csv(path: Path, columns: dict):
    names = list(columns)
    rows = zip(*(np.asarray(columns[k]) for k in names))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in rows:
            w.writerow([f"{float(x):.8g}" for x in row])


def _run_columns(run: SteeringRun, prefix="") -> dict:
    return {
        f"{prefix}delta_deg": _to_deg(run.delta),
        f"{prefix}rate_deg_s": _to_deg(run.rate),
        f"{prefix}delta_order_deg": _to_deg(run.delta_order),
        f"{prefix}Q_SG_kNm": np.asarray(run.Q_SG) / 1e3,
        f"{prefix}F_Q_kNm": np.asarray(run.F_Q) / 1e3,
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


def plot_zigzag(runs: list[SteeringRun], torques, *, title: str):
    """Rudder angle [deg] against time for one run per Q_SG,max in ``torques`` [N m], with the order."""
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(np.asarray(runs[0].t), _to_deg(runs[0].delta_order), "k--", lw=1, label="ordered")
    for Q, run in zip(torques, runs):
        ax.plot(np.asarray(run.t), _to_deg(run.delta), label=f"Q_SG,max = {Q / 1e3:.0f} kNm")
    ax.set(xlabel="t [s]", ylabel="rudder angle [deg]", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def plot_oil_loss(run: SteeringRun, *, t_fail, zeros, match, delta_deg, F_Q_kNm, ship_name: str):
    """The free-running rudder (5.10) after the oil loss at ``t_fail`` [s], and F_Q(delta) with its zeros."""
    fig, ax = _figure(1, 2, size=(11.0, 4.2))
    ax[0, 0].plot(run.t, _to_deg(run.delta), label="rudder angle")
    ax[0, 0].axvline(t_fail, color="r", lw=1, ls=":", label="oil pressure lost")
    if match is not None:
        ax[0, 0].axhline(match["delta_deg"], color="k", lw=1, ls="--", label="stable zero of F_Q")
    ax[0, 0].set(xlabel="t [s]", ylabel="delta [deg]", title=f"{ship_name}: free-running rudder (5.10)")
    ax[0, 1].plot(delta_deg, F_Q_kNm)
    ax[0, 1].axhline(0.0, color="k", lw=0.8)
    for z in zeros:
        if abs(z["delta_deg"]) <= 60:
            ax[0, 1].plot(z["delta_deg"], 0.0, "o" if z["stable"] else "x", color="k")
    ax[0, 1].set(xlabel="delta [deg]", ylabel="F_Q [kNm]", title="F_Q(delta): o stable, x unstable zero")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    ax[0, 0].legend()
    return fig


def plot_imo(traces: list[tuple[str, IMOResult, IMOResult | None]], *, Q_max, title: str):
    """The first side's IMO run per gear at ``Q_max`` [N m] and, where one passes, at the least passing torque."""
    fig, ax = _figure()
    ax = ax[0, 0]
    for name, res, at_min in traces:
        (line,) = ax.plot(res.t[0], _to_deg(res.delta[0]), label=f"{name}, {Q_max / 1e3:.0f} kNm")
        if at_min is not None:
            ax.plot(at_min.t[0], _to_deg(at_min.delta[0]), "--", color=line.get_color(), label=f"{name}, least passing")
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


def _case_zigzag(ship, c, out, *, torques=(1.0e6, 1.0e5), gear="piston", dt=0.01, duration=None, **zig):
    u, n = float(ship.u_ref), float(ship.n_ref)
    motion = ShipMotion.constant(u=u, n=n)
    order = zigzag_order(**zig)
    duration = float(order.t[-1]) + float(zig.get("half_period", 25.0)) if duration is None else duration
    n_steps = int(round(duration / dt))
    base = default_gear(gear, ship=ship)
    gears = jax.vmap(lambda Q: eqx.tree_at(lambda g: g.Q_max, base, Q))(_real(torques))
    runs = jax.vmap(lambda g: simulate(ship, c, g, motion, order, dt=dt, n_steps=n_steps, save_every=10))(gears)
    each = [jax.tree_util.tree_map(lambda x, i=i: x[i], runs) for i in range(len(torques))]
    cols = {"t_s": np.asarray(runs.t[0])}
    result = {"case": "zigzag", "ship": ship.name, "gear": gear, "u_m_s": u, "n_1_s": n, "runs": []}
    for Q, run in zip(torques, each):
        cols.update(_run_columns(run, f"Q{Q / 1e3:.0f}kNm_"))
        result["runs"].append({"Q_max_kNm": Q / 1e3, **_zigzag_metrics(run, order, base)})
    _write_csv(out / "timeseries.csv", cols)
    _save(plot_zigzag(each, torques, title=f"{ship.name}: rudder order +-10 deg ({gear})"), out / "zigzag.png")
    return result


def _case_oil_loss(ship, c, out, *, delta_start_deg=-10.0, t_fail=5.0, duration=60.0, gear="piston", **numerics):
    dt, save_every = numerics.pop("dt", 0.01), numerics.pop("save_every", 10)
    if numerics:
        raise TypeError(f"oil-loss: unknown option(s) {sorted(numerics)}")
    u, n = float(ship.u_ref), float(ship.n_ref)
    motion = ShipMotion.constant(u=u, n=n)
    g = default_gear(gear, ship=ship)
    order = step_order(delta_start_deg, initial_deg=delta_start_deg)
    n_steps = int(round(duration / dt))
    run = simulate(
        ship, c, g, motion, order, oil_loss(t_fail), delta0=math.radians(delta_start_deg), dt=dt, n_steps=n_steps,
        save_every=save_every,
    )  # fmt: skip
    final = float(_to_deg(run.delta[-1]))
    zeros = torque_free_angles(ship, c, u=u, n=n)
    stable = [z for z in zeros if z["stable"]]
    match = min(stable, key=lambda z: abs(z["delta_deg"] - final)) if stable else None
    result = {
        "case": "oil-loss",
        "ship": ship.name,
        "gear": gear,
        "u_m_s": u,
        "n_1_s": n,
        "delta_start_deg": delta_start_deg,
        "t_fail_s": t_fail,
        "final_delta_deg": final,
        "final_rate_deg_s": float(_to_deg(run.rate[-1])),
        "torque_free_delta_deg": None if match is None else match["delta_deg"],
        "torque_free_slope_Nm_per_deg": None if match is None else match["slope_Nm_per_deg"],
        "F_Q_zeros": zeros,
    }
    _write_csv(out / "timeseries.csv", {"t_s": np.asarray(run.t), **_run_columns(run)})
    dd = np.linspace(-60.0, 60.0, 1201)
    fq = np.asarray(evaluate(ship, c, u, 0.0, 0.0, n, jnp.deg2rad(dd)).F_Q) / 1e3
    fig = plot_oil_loss(run, t_fail=t_fail, zeros=zeros, match=match, delta_deg=dd, F_Q_kNm=fq, ship_name=ship.name)
    _save(fig, out / "oil_loss.png")
    return result


def _imo_gear_entry(name, res: IMOResult, mt) -> dict:
    return {
        "gear": name,
        "time_35_to_30_s": _json_float(jnp.max(res.time_35_to_30)),
        "reaches_35": bool(jnp.all(res.reaches_35)),
        "passes": bool(jnp.all(res.passes)),
        "final_delta_deg": [float(x) for x in _to_deg(res.final_delta)],
        "min_torque_kNm": _json_float(mt.Q_min / 1e3),
        "min_torque_bracket_kNm": [mt.bracket[0] / 1e3, mt.bracket[1] / 1e3],
        "time_at_min_torque_s": _json_float(mt.time_at_Q_min),
        "dtime_dQ_s_per_kNm": _json_float(mt.dtime_dQ * 1e3),
        "binding": mt.binding,
    }


def _case_imo(
    ship, c, out, *, Q_max=1.0e6, max_rate_deg_s=2.5, gears=("piston", "rotary-vane", "ram"), sides=(1.0, -1.0),
    dt=0.01, duration=40.0, rounds=3, points=12,
):  # fmt: skip
    u, n = full_speed_condition(ship)
    kw = dict(u=u, n=n, sides=sides, dt=dt, duration=duration)
    # with the default rate (65 deg in 28 s) no torque passes: the rate alone takes 28 s, plus the lag
    ample = imo_check(ship, c, default_gear("rotary-vane", ship=ship, Q_max=1e9), **kw)
    result = {
        "case": "imo",
        "ship": ship.name,
        "u_m_s": u,
        "n_1_s": n,
        "Q_max_kNm": Q_max / 1e3,
        "max_rate_deg_s": max_rate_deg_s,
        "time_ample_torque_default_rate_s": _json_float(jnp.max(ample.time_35_to_30)),
        "gears": [],
    }
    traces = []
    for name in gears:
        g = default_gear(name, ship=ship, max_rate=math.radians(max_rate_deg_s), Q_max=Q_max)
        res = imo_check(ship, c, g, **kw)
        mt = min_passing_torque(ship, c, g, rounds=rounds, points=points, **kw)
        result["gears"].append(_imo_gear_entry(name, res, mt))
        at_min = None
        if math.isfinite(mt.Q_min):
            at_min = imo_check(ship, c, eqx.tree_at(lambda x: x.Q_max, g, _real(mt.Q_min)), **kw)
        traces.append((name, res, at_min))
    title = f"{ship.name}: IMO 35 -> 30 deg at {u:.2f} m/s, {n:.3f} 1/s"
    _save(plot_imo(traces, Q_max=Q_max, title=title), out / "imo.png")
    return result


def _case_scenario(ship, c, out, path: Path):
    """A TOML scenario (:mod:`rudderjax.app.steering_scenario`): ``timeseries.csv``, ``scenario.png``."""
    doc = read_scenario(path)
    try:
        s = build_scenario(ship, doc)
        run = simulate(ship, c, s.gear, s.motion, s.order, s.fail, delta0=s.delta0, dt=s.dt, n_steps=s.n_steps)
    except (ValueError, TypeError, KeyError) as e:
        raise InputError(f"{path}: {type(e).__name__}: {e}") from None
    _write_csv(out / "timeseries.csv", {"t_s": np.asarray(run.t), **_run_columns(run)})
    _save(plot_scenario(run, title=f"{ship.name}: scenario {path.name}"), out / "scenario.png")
    return {
        "case": "scenario",
        "scenario": str(path),
        "ship": ship.name,
        "gear": s.gear_type,
        "failure": s.failure_kind,
        "final_delta_deg": float(_to_deg(run.delta[-1])),
        "max_delta_deg": float(_to_deg(run.delta).max()),
        "min_delta_deg": float(_to_deg(run.delta).min()),
    }


_CASES = {"zigzag": _case_zigzag, "oil-loss": _case_oil_loss, "imo": _case_imo}


def steer_case(case: str, ship_name: str, out_dir, **options) -> dict:
    """Run a steering case and write ``result.json``, ``timeseries.csv`` (not for "imo") and a PNG into ``out_dir``.

    Cases (sec. 5.3.3, at ukc 100 %):

    * ``"zigzag"``: Fig. 19a, rudder order +-10 deg alternating every 25 s at the approach condition
      (the ship's reference point), Q_SG,max = 1000 and 100 kNm (piston): ``zigzag.png``.
    * ``"oil-loss"``: Fig. 19b, the rudder held at -10 deg loses oil pressure at t = 5 s and runs free
      (5.10); ``result.json`` has ``final_delta_deg`` and ``torque_free_delta_deg`` (the stable zero
      of F_Q(delta) nearest the end angle) and every zero of F_Q: ``oil_loss.png``.
    * ``"imo"``: the 35 -> 30 deg check at full speed (:func:`rudderjax.steering.full_speed_condition`)
      per gear type at Q_SG,max = 1000 kNm and the least passing torque
      (:func:`rudderjax.steering.min_passing_torque`), with a gear of 2.5 deg/s (``max_rate_deg_s``; at
      65 deg in 28 s no torque passes, see ``time_ample_torque_default_rate_s``): ``imo.png``.
    * a path to a ``.toml`` scenario (or ``"scenario"`` with ``scenario=PATH``): see
      :mod:`rudderjax.app.steering_scenario` and docs/steering.md.

    Args:
        case: the case name or a scenario file.
        ship_name: a built-in ship (``"kcs-full"``; model-scale ships get the Froude-scaled gear) or a TOML file.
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
