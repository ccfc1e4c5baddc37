"""The standard manoeuvres: zigzag, turning circle, crash stop, replay of a measured delta(t), n(t); the
steady approach; and the figures the standard manoeuvre definitions ask for (ITTC 7.5-04-02-01).

Each manoeuvre starts from a steady straight run at the approach speed: with the propeller rate not
given it is solved for (:func:`approach_rate`: X(u = U0, v = r = delta = 0, n) = 0). Angles are in
degrees at this edge and a side ("port", "starboard") names the direction of the first turn; inside,
radians and this package's rudder sign. The figures are computed from the saved trajectory with
NumPy (interpolated to the exact crossings); the trajectory itself is differentiable.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import as_real
from ..steering import ship_gear
from .control import Manoeuvre, side_sign
from .equations import drift_and_yaw, ship_forces
from .integrate import Trajectory, simulate
from .propeller import FourQuadrantThrust
from .rudder import FourQuadrantRudder
from .ships import ManoeuvringShip

__all__ = [
    "ManoeuvreResult",
    "approach_rate",
    "zigzag",
    "turning_circle",
    "crash_stop",
    "replay",
    "zigzag_metrics",
    "turning_metrics",
    "stopping_metrics",
    "default_dt",
]


@dataclasses.dataclass
class ManoeuvreResult:
    """A manoeuvre's figures and trajectory.

    Attributes:
        kind: "zigzag", "turning", "stop" or "replay"; metrics: the figures (SI, degrees where named
            ``_deg``) as a JSON-ready dict; trajectory: the :class:`~rudderjax.manoeuvring.Trajectory`
            (NumPy arrays); ship: the ship's name; options: the components and steering used.
    """

    kind: str
    metrics: dict
    trajectory: Trajectory
    ship: str
    options: dict


def approach_rate(
    mship: ManoeuvringShip,
    speed=None,
    *,
    rudder=None,
    propeller=None,
    torque_model="5.3",
    iterations: int = 40,
):
    """The propeller rate n [1/s] of the steady straight run at ``speed`` [m/s] (default ``mship.U0``).

    Newton's method on X(u = speed, v = r = delta = 0, n) = 0 in JAX (``vmap``-able; the slope from a
    relative step of 1e-6), from the rate of J = 0.4 at the MMG wake.
    """
    U = as_real(mship.U0 if speed is None else speed)
    h = 1e-6

    def newton(_, n):
        # X at n and at n (1 + h) in one broadcast call (one copy of the model in the compiled loop)
        pair = n * jnp.stack([1.0, 1.0 + h])
        X = ship_forces(mship, U, 0.0, 0.0, pair, 0.0, rudder=rudder, propeller=propeller, torque_model=torque_model).X
        slope = (X[1] - X[0]) / (h * n)
        return jnp.maximum(n - X[0] / slope, 0.05 * n0)

    n0 = U * (1.0 - mship.propeller.w_P0) / (0.4 * mship.ship.propeller.D_P)
    return jax.lax.fori_loop(0, iterations, newton, n0)


def default_dt(mship: ManoeuvringShip) -> float:
    """The default time step [s]: L_pp / U0 / 100 (0.40 s for the full-scale KVLCC2; overshoots and turning
    figures change by less than 1e-3 deg and 1e-3 % between this and a quarter of it)."""
    return mship.time_scale / 100.0


def _options(rudder, propeller, steering, torque_model, gear, failure):
    """The components and steering of a run (the rudder and the thrust model as objects, defaults filled in)."""
    return dict(
        rudder=FourQuadrantRudder() if rudder is None else rudder,
        propeller=FourQuadrantThrust() if propeller is None else propeller,
        steering=steering,
        torque_model=torque_model,
        gear=gear,
        failure=failure,
    )


def _run(mship, man, *, u0, duration, dt, options):
    """Simulate at least ``duration`` [s]: the number of saved points is rounded up to a power of two (at
    least 256), so that manoeuvres of similar lengths share one compiled program; the trajectory is cut
    back to ``duration`` afterwards. With the steering gear the default step is at most the servo's tau
    (the explicit integration of its lag needs dt < 2 tau)."""
    if dt is None:
        dt = default_dt(mship)
        if options["steering"] == "gear":
            gear = options["gear"] if options["gear"] is not None else ship_gear(mship.ship)
            dt = min(dt, float(gear.tau))
    dt = float(dt)
    save_every = max(1, int(round(0.0125 * mship.time_scale / dt)))
    iterations = duration / dt + 2 * man.n_reversals  # a zigzag spends two iterations more per reversal
    n_saved = max(256, 1 << int(math.ceil(math.log2(max(iterations / save_every, 1.0)))))
    traj = simulate(mship, man, u0=u0, dt=dt, n_steps=n_saved * save_every, save_every=save_every, **options)
    t = np.asarray(traj.t)
    reached = np.nonzero(t >= duration - 1e-9 * dt)[0]
    end = int(reached[0]) + 1 if reached.size else n_saved + 1  # up to the first saved time >= duration
    keep = np.r_[True, np.diff(t[:end]) > 0]  # a state saved twice (the iteration that found a reversal) once
    reversals = np.asarray(traj.reversals)
    reversals = np.where(reversals <= t[end - 1], reversals, np.asarray(man.initial_reversals()))  # those in the run kept
    return Trajectory(*(np.asarray(x)[:end][keep] for x in traj[:-1]), reversals)


def _speed_and_rate(mship, speed, n, options):
    speed = float(mship.U0) if speed is None else float(speed)
    if n is None:
        keys = ("rudder", "propeller", "torque_model")
        n = float(approach_rate(mship, speed, **{k: options[k] for k in keys}))
    return speed, float(n)


def _public(options):
    """What a run records of its components (``result.json``): the rudder's and the thrust model's names,
    the four-quadrant rudder's ``x_form``, the steering and the torque model."""
    rudder = options["rudder"]
    return {
        "rudder": rudder.name,
        "propeller": options["propeller"].name,
        "steering": options["steering"],
        **({"x_form": rudder.x_form} if isinstance(rudder, FourQuadrantRudder) else {}),
        "torque_model": options["torque_model"],
    }


def zigzag(
    mship: ManoeuvringShip,
    angle_deg: float = 10.0,
    check_deg: float | None = None,
    *,
    first: str = "starboard",
    n=None,
    speed=None,
    duration=None,
    dt=None,
    rudder=None,
    propeller=None,
    steering="servo",
    torque_model="5.3",
    gear=None,
    failure=None,
    offset_deg: float = 0.0,
) -> ManoeuvreResult:
    """A zigzag ``angle_deg``/``check_deg`` (default check = angle) with the first order to ``first``.

    Returns a :class:`ManoeuvreResult` whose metrics are ``overshoot_deg`` (first, second, ...),
    ``time_to_second_execute_s``, ``approach_speed_m_s``, ``n_1_s`` (see :func:`zigzag_metrics`).
    Duration default: 15 L_pp / U0 (600 s for the full-scale KVLCC2). ``offset_deg`` (package sign, default
    0) is added to every order: a test about a measured neutral rudder angle delta_0 is the zigzag with
    ``offset_deg = -delta_0`` in this port-starboard symmetric model (:meth:`Manoeuvre.make_zigzag`).
    """
    options = _options(rudder, propeller, steering, torque_model, gear, failure)
    speed, n = _speed_and_rate(mship, speed, n, options)
    check_deg = angle_deg if check_deg is None else check_deg
    man = Manoeuvre.make_zigzag(np.deg2rad(angle_deg), np.deg2rad(check_deg), side_sign(first), n, offset=np.deg2rad(offset_deg))
    duration = 15.0 * mship.time_scale if duration is None else duration
    traj = _run(mship, man, u0=speed, duration=duration, dt=dt, options=options)
    metrics = zigzag_metrics(traj, check_deg=check_deg, first=first)
    metrics.update(
        approach_speed_m_s=speed, n_1_s=n, angle_deg=angle_deg, check_deg=check_deg, first=first, offset_deg=offset_deg
    )
    return ManoeuvreResult("zigzag", metrics, traj, mship.name, _public(options))


def turning_circle(
    mship: ManoeuvringShip,
    angle_deg: float = 35.0,
    *,
    first: str = "starboard",
    n=None,
    speed=None,
    duration=None,
    dt=None,
    rudder=None,
    propeller=None,
    steering="servo",
    torque_model="5.3",
    gear=None,
    failure=None,
) -> ManoeuvreResult:
    """A turning circle with the rudder ordered to ``angle_deg`` to ``first`` at t = 0.

    Metrics: ``advance_m``, ``transfer_m``, ``tactical_diameter_m``, ``L_pp_m``, ``steady_speed_ratio``,
    ``steady_drift_deg``, ``time_to_90_s``, ``time_to_180_s`` (see :func:`turning_metrics`). Duration
    default: 25 L_pp / U0.
    """
    options = _options(rudder, propeller, steering, torque_model, gear, failure)
    speed, n = _speed_and_rate(mship, speed, n, options)
    delta = side_sign(first) * np.deg2rad(angle_deg)
    man = Manoeuvre.table([0.0, 1.0], [delta, delta], [0.0, 1.0], [n, n])
    duration = 25.0 * mship.time_scale if duration is None else duration
    traj = _run(mship, man, u0=speed, duration=duration, dt=dt, options=options)
    metrics = turning_metrics(traj, L_pp=float(mship.ship.L_pp), U0=speed)
    metrics.update(approach_speed_m_s=speed, n_1_s=n, angle_deg=angle_deg, first=first)
    return ManoeuvreResult("turning", metrics, traj, mship.name, _public(options))


def crash_stop(
    mship: ManoeuvringShip,
    *,
    n=None,
    speed=None,
    astern_ratio: float = 1.0,
    reversal_time=None,
    duration=None,
    dt=None,
    rudder=None,
    propeller=None,
    steering="servo",
    torque_model="5.3",
    gear=None,
    failure=None,
) -> ManoeuvreResult:
    """A crash stop: from the approach, the propeller rate is reversed linearly from n to -astern_ratio n over
    ``reversal_time`` (default 0.5 L_pp / U0, 20 s for the full-scale KVLCC2), the rudder held at 0.

    The ship passes through quadrant 2 of the propeller and the rudder (u > 0, n < 0): it needs the
    four-quadrant propeller and rudder (the MMG polynomials are first-quadrant fits).
    Metrics: ``track_reach_m``, ``lateral_deviation_m``, ``time_to_stop_s`` (:func:`stopping_metrics`).
    """
    options = _options(rudder, propeller, steering, torque_model, gear, failure)
    if not isinstance(options["rudder"], FourQuadrantRudder) or not isinstance(options["propeller"], FourQuadrantThrust):
        raise ValueError("a crash stop needs the four-quadrant rudder and thrust (quadrant 2), not the MMG ones")
    speed, n = _speed_and_rate(mship, speed, n, options)
    t_rev = 0.5 * mship.time_scale if reversal_time is None else float(reversal_time)
    man = Manoeuvre.table([0.0, 1.0], [0.0, 0.0], [0.0, t_rev], [n, -astern_ratio * n])
    duration = 25.0 * mship.time_scale if duration is None else duration
    traj = _run(mship, man, u0=speed, duration=duration, dt=dt, options=options)
    metrics = stopping_metrics(traj)
    metrics.update(approach_speed_m_s=speed, n_1_s=n, n_astern_1_s=-astern_ratio * n, reversal_time_s=t_rev)
    return ManoeuvreResult("stop", metrics, traj, mship.name, _public(options))


def replay(
    mship: ManoeuvringShip,
    t,
    delta_deg,
    n,
    *,
    speed=None,
    dt=None,
    steering="prescribed",
    rudder=None,
    propeller=None,
    torque_model="5.3",
    gear=None,
    failure=None,
) -> ManoeuvreResult:
    """The model driven by a measured rudder angle delta(t) [deg, this package's sign] and propeller rate
    n(t) [1/s] from a straight start at ``speed`` (default U0). ``steering="prescribed"`` uses the measured
    angle as it is; ``"servo"`` or ``"gear"`` treat it as the order."""
    t = np.asarray(t, float)
    options = _options(rudder, propeller, steering, torque_model, gear, failure)
    speed = float(mship.U0) if speed is None else float(speed)
    man = Manoeuvre.table(t - t[0], np.deg2rad(np.asarray(delta_deg, float)), t - t[0], np.asarray(n, float))
    traj = _run(mship, man, u0=speed, duration=float(t[-1] - t[0]), dt=dt, options=options)
    metrics = {
        "duration_s": float(t[-1] - t[0]),
        "approach_speed_m_s": speed,
        "final_heading_deg": float(np.rad2deg(traj.psi[-1])),
    }
    return ManoeuvreResult("replay", metrics, traj, mship.name, _public(options))


# --------------------------------------------------------------------------------------------- figures


def _crossing(t, h, level):
    """First time where h (from below) reaches level, linearly interpolated, and the index after it; None if never."""
    above = np.nonzero(h >= level)[0]
    if above.size == 0 or above[0] == 0:
        return None, None
    k = int(above[0])
    w = (level - h[k - 1]) / (h[k] - h[k - 1])
    return float(t[k - 1] + w * (t[k] - t[k - 1])), k


def _peak(t, h, lo, hi):
    """Maximum of h on indices [lo, hi), refined by a parabola through its neighbours; None at a window edge."""
    if hi - lo < 3:
        return None
    k = lo + int(np.argmax(h[lo:hi]))
    if k in (lo, hi - 1):
        return None
    a, b, c = h[k - 1], h[k], h[k + 1]
    den = a - 2 * b + c
    return float(b - 0.125 * (a - c) ** 2 / den) if den != 0 else float(b)


def zigzag_metrics(traj: Trajectory, *, check_deg: float, first: str) -> dict:
    """Overshoot angles [deg] (heading beyond the check angle after each reversal: first, second, ...) and
    the time to the second execute (the first reversal) [s], from a zigzag's trajectory."""
    t = np.asarray(traj.t)
    h = -side_sign(first) * np.rad2deg(np.asarray(traj.psi))  # > 0 towards the first turn
    rev = np.asarray(traj.reversals)
    rev = rev[rev < 1e11]
    idx = [int(np.searchsorted(t, x)) for x in rev] + [len(t)]
    overshoots = []
    for i in range(len(rev)):
        sign = 1.0 if i % 2 == 0 else -1.0
        peak = _peak(t, sign * h, idx[i], idx[i + 1])
        if peak is None:
            break
        overshoots.append(peak - check_deg)
    return {
        "overshoot_deg": overshoots,
        "time_to_second_execute_s": float(rev[0]) if rev.size else None,
        "reversal_times_s": [float(x) for x in rev],
    }


def turning_metrics(traj: Trajectory, *, L_pp: float, U0: float) -> dict:
    """Advance, transfer (at 90 deg heading change), tactical diameter (at 180 deg) [m] relative to the
    execute position (t = 0) and the original course; steady speed ratio U/U0 and drift [deg] (means
    over the last tenth of the run); times to 90 and 180 deg [s]."""
    t, x, y = (np.asarray(a) for a in (traj.t, traj.x, traj.y))
    h = np.abs(np.rad2deg(np.asarray(traj.psi)))
    out = {"L_pp_m": L_pp}
    for level, names in (
        (90.0, ("advance_m", "transfer_m", "time_to_90_s")),
        (180.0, (None, "tactical_diameter_m", "time_to_180_s")),
    ):
        tc, k = _crossing(t, h, level)
        if tc is None:
            out.update({n: None for n in names if n})
            continue
        if names[0]:
            out[names[0]] = float(np.interp(tc, t, x))
        out[names[1]] = float(abs(np.interp(tc, t, y)))
        out[names[2]] = tc
    tail = slice(int(0.9 * len(t)), None)
    U = np.hypot(traj.u, traj.v)
    beta = np.rad2deg(np.arctan2(-np.asarray(traj.v), np.asarray(traj.u)))
    out["steady_speed_ratio"] = float(np.mean(U[tail]) / U0)
    out["steady_drift_deg"] = float(np.mean(np.abs(beta[tail])))
    out["steady_yaw_rate_deg_s"] = float(np.mean(np.abs(np.rad2deg(traj.r[tail]))))
    return out


def stopping_metrics(traj: Trajectory) -> dict:
    """Time to stop (u = 0) [s], track reach (distance along the path) [m], head reach (along the original
    course) and lateral deviation (across it) [m] at that time; None where the ship does not stop."""
    t, u = np.asarray(traj.t), np.asarray(traj.u)
    tc, k = _crossing(t, -u, 0.0)
    if tc is None:
        return {"time_to_stop_s": None, "track_reach_m": None, "head_reach_m": None, "lateral_deviation_m": None}
    U = np.hypot(u, traj.v)
    path = np.concatenate([[0.0], np.cumsum(0.5 * (U[1:] + U[:-1]) * np.diff(t))])
    return {
        "time_to_stop_s": tc,
        "track_reach_m": float(np.interp(tc, t, path)),
        "head_reach_m": float(np.interp(tc, t, traj.x)),
        "lateral_deviation_m": float(np.interp(tc, t, traj.y)),
    }


def drift_angle_deg(traj: Trajectory, L_pp: float):
    """beta [deg] along a trajectory (NumPy)."""
    beta, _ = drift_and_yaw(jnp.asarray(traj.u), jnp.asarray(traj.v), jnp.asarray(traj.r), L_pp)
    return np.rad2deg(np.asarray(beta))
