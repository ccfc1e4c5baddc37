"""The manoeuvres run by ``rudderjax manoeuvre``: zigzag, turning circle, crash stop, replay; their
``result.json``, ``timeseries.csv`` and figures (the track with the ship's outline at intervals, heading
and rudder angle against time, the turning circle with its advance and tactical diameter marked).

The physics is :mod:`rudderjax.manoeuvring`; this module reads the replay file, writes the files and
draws the figures (each ``plot_*`` returns a :class:`matplotlib.figure.Figure`). Degrees, "port" and
"starboard" here, at the edge. The rudder angle in files is this package's (> 0 trailing edge to port,
which turns the bow to port; a starboard rudder is negative).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from ..io import InputError, read_numeric_csv
from .plots import new_figure, save_figure

__all__ = ["CASES", "run_manoeuvre_case", "read_replay", "plot_track", "plot_time_histories", "plot_turning"]

CASES = ("zigzag", "turning", "stop", "replay")


def _json_ready(x):
    if isinstance(x, dict):
        return {k: _json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_ready(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def read_replay(path):
    """A replay file: CSV with columns ``t`` [s], ``delta_deg`` (this package's sign) and ``n`` [1/s]
    (optional: ``psi_deg``, ``u``, ``v``, ``r_deg_s`` measured, for comparison). Errors name the file."""
    table = read_numeric_csv(path, required=["t", "delta_deg", "n"])
    t = table["t"]
    if t.size < 2 or not np.all(np.diff(t) > 0):
        raise InputError(f"{path}: column 't' must have at least 2 rows and increase strictly")
    return table


def _run(mship, case, *, angle, check, first, replay, speed, n, options, duration, dt):
    from .. import manoeuvring as mv

    if case == "zigzag":
        return mv.zigzag(mship, angle, check, first=first, n=n, speed=speed, duration=duration, dt=dt, **options)
    if case == "turning":
        return mv.turning_circle(mship, angle, first=first, n=n, speed=speed, duration=duration, dt=dt, **options)
    if case == "stop":
        try:
            return mv.crash_stop(mship, n=n, speed=speed, duration=duration, dt=dt, **options)
        except ValueError as e:
            raise InputError(f"--case stop: {e}") from None
    return mv.replay(mship, replay["t"], replay["delta_deg"], replay["n"], speed=speed, dt=dt, **options)


def _columns(traj, prefix=""):
    beta = np.rad2deg(np.arctan2(-traj.v, traj.u))
    return {
        f"{prefix}t_s": traj.t,
        f"{prefix}x_m": traj.x,
        f"{prefix}y_m": traj.y,
        f"{prefix}psi_deg": np.rad2deg(traj.psi),
        f"{prefix}u_m_s": traj.u,
        f"{prefix}v_m_s": traj.v,
        f"{prefix}r_deg_s": np.rad2deg(traj.r),
        f"{prefix}beta_deg": beta,
        f"{prefix}delta_deg": np.rad2deg(traj.delta),
        f"{prefix}delta_order_deg": np.rad2deg(traj.delta_order),
        f"{prefix}n_1_s": traj.n,
        f"{prefix}F_Q_kNm": traj.F_Q / 1e3,
    }


def _write_csv(path: Path, columns: dict):
    names = list(columns)
    length = min(len(np.asarray(v)) for v in columns.values())
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(length):
            w.writerow([f"{float(np.asarray(columns[k])[i]):.8g}" for k in names])


def run_manoeuvre_case(
    ship: str,
    case: str,
    out_dir,
    *,
    angle: float | None = None,
    check: float | None = None,
    first: str = "starboard",
    input=None,
    speed=None,
    n=None,
    rudder: str = "four-quadrant",
    propeller: str = "four-quadrant",
    steering: str | None = None,
    gear_torque_kNm=None,
    duration=None,
    dt=None,
    x_form: str = "difference",
) -> dict:
    """Run one manoeuvre and write ``result.json``, ``timeseries.csv``, ``track.png``, ``timeseries.png``
    (and ``turning.png`` for a turning circle) into ``out_dir``; ``rudder="both"`` runs the four-quadrant
    and the MMG rudder and reports both (the MMG one under ``"mmg_rudder"``). ``steering`` defaults to
    "servo" ("prescribed" for a replay: the measured rudder angle as it is). Returns the result."""
    from .. import manoeuvring as mv
    from ..steering import ship_gear

    if case not in CASES:
        raise InputError(f"--case must be one of {list(CASES)}, got {case!r}")
    if case == "replay" and not input:
        raise InputError("--case replay needs --input FILE (columns t, delta_deg, n)")
    replay = read_replay(input) if case == "replay" else None
    steering = steering or ("prescribed" if case == "replay" else "servo")
    angle = (35.0 if case == "turning" else 10.0) if angle is None else float(angle)
    mship = mv.load_manoeuvring_ship(ship)
    gear = None
    if steering == "gear":
        overrides = {"max_rate": float(mship.max_rate)}
        if gear_torque_kNm is not None:
            overrides["Q_max"] = 1e3 * float(gear_torque_kNm)
        gear = ship_gear(mship.ship, **overrides)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    # the command line's names of the components, as the objects of rudderjax.manoeuvring
    rudders = {"four-quadrant": mv.FourQuadrantRudder(x_form=x_form), "mmg": mship.mmg_rudder}
    thrusts = {"four-quadrant": mv.FourQuadrantThrust(), "mmg": mship.mmg_thrust}
    if propeller not in thrusts or (rudder not in rudders and rudder != "both"):
        raise InputError(
            f"--rudder {rudder!r}, --propeller {propeller!r}: "
            "the rudder is four-quadrant, mmg or both; the thrust four-quadrant or mmg"
        )
    for rud in ("four-quadrant", "mmg") if rudder == "both" else (rudder,):
        options = dict(rudder=rudders[rud], propeller=thrusts[propeller], steering=steering, gear=gear)
        runs[rud] = _run(
            mship,
            case,
            angle=angle,
            check=check,
            first=first,
            replay=replay,
            speed=speed,
            n=n,
            options=options,
            duration=duration,
            dt=dt,
        )
    return _write(mship, case, runs, out, angle=angle, replay=replay, both=rudder == "both")


def _write(mship, case, runs, out: Path, *, angle, replay, both) -> dict:
    """``result.json``, ``timeseries.csv`` and the figures of the runs (the first the main one; with
    ``both`` the MMG rudder's beside it, under ``"mmg_rudder"`` and columns ``mmg_*``). Returns the result."""
    main = next(iter(runs.values()))
    result = {"ship": mship.name, "case": case, **main.options, **main.metrics}
    columns = _columns(main.trajectory)
    if both:
        result["mmg_rudder"] = runs["mmg"].metrics
        columns.update(_columns(runs["mmg"].trajectory, prefix="mmg_"))
    (out / "result.json").write_text(json.dumps(_json_ready(result), indent=1))
    _write_csv(out / "timeseries.csv", columns)
    L, B = float(mship.ship.L_pp), float(mship.ship.B)
    labels = {"four-quadrant": "four-quadrant rudder", "mmg": "MMG rudder"}
    named = [(labels[k], r.trajectory) for k, r in runs.items()]
    save_figure(plot_track(named, L_pp=L, B=B, title=f"{mship.name}: {case}"), out / "track.png")
    save_figure(plot_time_histories(named, title=f"{mship.name}: {case}", measured=replay), out / "timeseries.png")
    if case == "turning":
        title = f"{mship.name}: {angle:g} deg turning circle"
        save_figure(plot_turning(main.trajectory, main.metrics, L_pp=L, B=B, title=title), out / "turning.png")
    return result


# --------------------------------------------------------------------------------------------- figures


def _outline(x, y, psi, L, B):
    """The ship's waterline outline (a pointed bow) at midship position (x north, y east) and heading psi."""
    s = np.array([-0.5, 0.35, 0.5, 0.35, -0.5, -0.5])
    b = np.array([-0.5, -0.5, 0.0, 0.5, 0.5, -0.5])
    X, Y = s * L, b * B
    c, sn = math.cos(psi), math.sin(psi)
    return x + c * X - sn * Y, y + sn * X + c * Y


def plot_track(runs, *, L_pp: float, B: float, title: str = "", n_outlines: int = 8):
    """The track(s) (north up, east right) with the ship's outline at ``n_outlines`` equal intervals.

    Args:
        runs: ``[(label, trajectory), ...]``; L_pp, B: the ship's length and breadth [m].
    """
    fig, ax = new_figure(figsize=(6.5, 6.0), constrained_layout=True)
    for k, (label, tr) in enumerate(runs):
        line = ax.plot(tr.y, tr.x, lw=1.4, label=label, ls="-" if k == 0 else "--")[0]
        for i in np.linspace(0, len(tr.t) - 1, n_outlines).astype(int):
            ox, oy = _outline(float(tr.x[i]), float(tr.y[i]), float(tr.psi[i]), L_pp, B)
            ax.fill(oy, ox, color=line.get_color(), alpha=0.25, lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("y (east) [m]")
    ax.set_ylabel("x (north) [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def plot_time_histories(runs, *, title: str = "", measured=None):
    """Heading and rudder angle (ordered and actual) against time [deg], and the speed ratio.

    Args:
        runs: ``[(label, trajectory), ...]``; measured: an optional replay table (``t``, ``delta_deg``,
            optionally ``psi_deg``) drawn in black.
    """
    fig, axes = new_figure(3, 1, figsize=(7.5, 7.0), constrained_layout=True, sharex=True)
    for k, (label, tr) in enumerate(runs):
        ls = "-" if k == 0 else "--"
        axes[0].plot(tr.t, np.rad2deg(tr.psi), ls=ls, label=f"heading, {label}")
        axes[1].plot(tr.t, np.rad2deg(tr.delta), ls=ls, label=f"rudder, {label}")
        if k == 0:
            axes[1].plot(tr.t, np.rad2deg(tr.delta_order), color="0.5", lw=0.8, label="order")
        axes[2].plot(tr.t, np.hypot(tr.u, tr.v) / float(tr.u[0]), ls=ls, label=label)
    if measured is not None and "psi_deg" in measured:
        axes[0].plot(measured["t"] - measured["t"][0], measured["psi_deg"], "k", lw=0.8, label="measured")
    axes[0].set_ylabel("heading psi [deg]")
    axes[1].set_ylabel("rudder delta [deg]\n(> 0 to port)")
    axes[2].set_ylabel("U / U0 [-]")
    axes[2].set_xlabel("t [s]")
    axes[0].set_title(title)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    return fig


def plot_turning(traj, metrics: dict, *, L_pp: float, B: float, title: str = ""):
    """A turning circle: the track with the advance (at 90 deg heading change) and the tactical diameter (at
    180 deg) marked, both in ship lengths."""
    fig, ax = new_figure(figsize=(6.5, 6.0), constrained_layout=True)
    ax.plot(traj.y, traj.x, lw=1.5, color="C0")
    for i in np.linspace(0, len(traj.t) - 1, 10).astype(int):
        ox, oy = _outline(float(traj.x[i]), float(traj.y[i]), float(traj.psi[i]), L_pp, B)
        ax.fill(oy, ox, color="C0", alpha=0.2, lw=0.5)
    side = 1.0 if float(traj.y[-1]) >= 0 else -1.0
    adv, td, tr = metrics.get("advance_m"), metrics.get("tactical_diameter_m"), metrics.get("transfer_m")
    if adv is not None:
        ax.annotate("", xy=(0, adv), xytext=(0, 0), arrowprops={"arrowstyle": "<->", "color": "C3"})
        ax.text(
            0.02 * side * L_pp,
            0.5 * adv,
            f" advance {adv:.0f} m\n ({adv / L_pp:.2f} L)",
            color="C3",
            fontsize=8,
            ha="left" if side > 0 else "right",
        )
        ax.axhline(adv, color="C3", lw=0.6, ls=":")
    if td is not None:
        ax.annotate("", xy=(side * td, -0.15 * L_pp), xytext=(0, -0.15 * L_pp), arrowprops={"arrowstyle": "<->", "color": "C2"})
        ax.text(
            0.5 * side * td,
            -0.35 * L_pp,
            f"tactical diameter {td:.0f} m ({td / L_pp:.2f} L)",
            color="C2",
            fontsize=8,
            ha="center",
        )
        ax.axvline(side * td, color="C2", lw=0.6, ls=":")
    if tr is not None:
        ax.axvline(side * tr, color="C1", lw=0.6, ls=":")
        ax.text(side * tr, 0.05 * L_pp, f" transfer {tr:.0f} m", color="C1", fontsize=7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("y (east) [m]")
    ax.set_ylabel("x (north) [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return fig
