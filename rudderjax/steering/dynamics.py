"""The rudder equation (5.7) integrated in time, and the angles where the free-running rudder (5.10) rests.

The rudder angle obeys (5.7), written as the first-order system of sec. 5.3.2 (a_1 = delta, a_2 = rate)::

    d delta / dt = rate
    d rate  / dt = (Q_SG - F_Q - Q_damp - Q_fric) / I_ZZ,rudder            (5.7), (5.10) when Q_SG = 0
    I_ZZ,rudder  = m_rudder r_stock^2 (+ added inertia, default 0)          (5.11)

F_Q is the model's own torque (:func:`rudderjax.evaluate`, positive when it acts to reduce delta); the
gear torque Q_SG, the damping and the friction are those of :func:`rudderjax.steering.gear_torques`.
The integrator is a fixed-step classical Runge-Kutta (RK4) in ``jax.lax.scan``: see :func:`simulate`.

Rudder stops at +-``gear.stop``: the contact is inelastic (restitution 0). After each step a rudder
beyond a stop is put on it, and its rate, if it points outwards, set to 0; the stop then takes whatever
torque pushes the rudder into it, and the rudder leaves it as soon as the net torque points inwards.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import as_real, rk4_step
from ..model import evaluate, select_coefficients
from ..ship import Ship
from .gear import SteeringGear, gear_torques
from .inputs import Failure, RudderOrder, ShipMotion, no_failure

__all__ = ["SteeringRun", "simulate", "crossing_time", "torque_free_angles"]


class SteeringRun(NamedTuple):
    """A simulated rudder time history (radians, SI), one entry per saved step.

    Attributes:
        t: time [s]; delta: rudder angle [rad]; rate: rudder rate [rad/s];
        delta_order: ordered angle [rad]; Q_SG: gear torque [N m]; F_Q: hydrodynamic torque [N m];
        Q_avail: available gear torque [N m].
    """

    t: jax.Array
    delta: jax.Array
    rate: jax.Array
    delta_order: jax.Array
    Q_SG: jax.Array
    F_Q: jax.Array
    Q_avail: jax.Array


def simulate(
    ship: Ship,
    coefficients,
    gear: SteeringGear,
    motion: ShipMotion,
    order: RudderOrder,
    fail: Failure | None = None,
    *,
    delta0=0.0,
    rate0=0.0,
    t0=0.0,
    dt=0.01,
    n_steps: int,
    save_every: int = 1,
    torque_model: str = "5.3",
) -> SteeringRun:
    """Integrate the rudder equation (5.7) with a fixed-step RK4 in ``jax.lax.scan``.

    Jitted, pure: ``jax.vmap`` over any leaf (torques, failure times, start angles, motions) and
    ``jax.grad`` with respect to every parameter go through it. RK4 is used because the right-hand
    side is smooth by construction (tanh, softplus, sigmoid) apart from the kinks of the tabulated
    coefficients and the gear's drive at zero rate command; its error at the default ``dt`` is measured
    in ``docs/guides/steering.md``. Keep ``dt`` below about ``2 tau`` (the servo's own time scale) for
    stability. The rudder stops at +-``gear.stop`` are inelastic (module docstring).

    Args:
        ship: a :class:`rudderjax.Ship`; coefficients: one coefficient set (or a per-ukc collection:
            ukc 1.0 is used).
        gear: the :class:`SteeringGear`; motion: the :class:`ShipMotion`; order: the :class:`RudderOrder`.
        fail: a :class:`Failure` (default: none).
        delta0, rate0: initial rudder angle [rad] and rate [rad/s]; t0: initial time [s].
        dt: time step [s]; n_steps: number of steps (static); save_every: keep every k-th step (static).
        torque_model: "2.9", "5.3" (default) or "5.12" (static).

    Returns:
        :class:`SteeringRun` with ``n_steps // save_every + 1`` entries (the start included).
    """
    # every argument passed explicitly and as an array, so that equal calls share one compiled program
    return _simulate(
        ship,
        select_coefficients(coefficients),
        gear,
        motion,
        order,
        no_failure() if fail is None else fail,
        as_real(delta0),
        as_real(rate0),
        as_real(t0),
        as_real(dt),
        n_steps=int(n_steps),
        save_every=int(save_every),
        torque_model=torque_model,
    )


def _on_stops(y, stop):
    """The state (delta, rate) after an inelastic contact with the stops at +-stop [rad]."""
    delta, rate = y[0], y[1]
    beyond = jnp.abs(delta) > stop
    rate = jnp.where(beyond & (delta * rate > 0), 0.0, rate)
    return jnp.stack([jnp.clip(delta, -stop, stop), rate])


@functools.partial(jax.jit, static_argnames=("n_steps", "save_every", "torque_model"))
def _simulate(ship, coefficients, gear, motion, order, fail, delta0, rate0, t0, dt, *, n_steps, save_every, torque_model):
    """:func:`simulate`, compiled once per static configuration."""

    def torques_at(t, y):
        return gear_torques(ship, coefficients, gear, motion, order, fail, t, y[0], y[1], torque_model=torque_model)

    def rhs(t, y):
        return jnp.stack([y[1], torques_at(t, y).accel])

    def rk4(y, k):
        return _on_stops(rk4_step(rhs, t0 + k * dt, y, dt), gear.stop), None

    def block(y, j):
        y, _ = jax.lax.scan(rk4, y, j * save_every + jnp.arange(save_every))
        return y, y

    y0 = _on_stops(jnp.stack([delta0, rate0]), gear.stop)
    n_saved = n_steps // save_every
    _, ys = jax.lax.scan(block, y0, jnp.arange(n_saved))
    ys = jnp.concatenate([y0[None], ys])
    t = t0 + dt * save_every * jnp.arange(n_saved + 1)
    diag = jax.vmap(torques_at)(t, ys)
    return SteeringRun(
        t=t,
        delta=ys[:, 0],
        rate=ys[:, 1],
        delta_order=diag.delta_order,
        Q_SG=diag.Q_SG,
        F_Q=diag.F_Q,
        Q_avail=diag.Q_avail,
    )


def crossing_time(t, delta, target):
    """First time [s] at which ``delta`` [rad] passes ``target`` [rad], linearly interpolated; inf if never.

    The direction is that from ``delta[0]`` to ``target``. Differentiable with respect to the
    trajectory (so ``jax.grad`` of a time-to-angle through :func:`simulate` works); the gradient is 0
    where the target is never reached.
    """
    s = (delta - target) * jnp.sign(delta[0] - target)
    crossed = (s[:-1] > 0) & (s[1:] <= 0)
    reached = jnp.any(crossed)
    k = jnp.argmax(crossed)
    s0, s1 = s[k], s[k + 1]
    denom = jnp.where(reached, s0 - s1, 1.0)
    t_cross = t[k] + (t[k + 1] - t[k]) * jnp.where(reached, s0, 0.0) / denom
    return jnp.where(reached, t_cross, jnp.inf)


def torque_free_angles(
    ship: Ship,
    coefficients,
    *,
    u,
    n,
    v=0.0,
    r=0.0,
    delta_min_deg=-180.0,
    delta_max_deg=180.0,
    step_deg=0.01,
    torque_model: str = "5.3",
) -> list[dict]:
    """The zeros of the model's F_Q(delta) at one ship motion: where the free-running rudder (5.10) can rest.

    Scans [delta_min_deg, delta_max_deg] at ``step_deg`` (the whole circle by default; pass the stops,
    +-``gear.stop``, for where a rudder can actually rest) and interpolates each sign change. A zero is
    stable when dF_Q/d delta > 0 (F_Q > 0 reduces delta, so a larger angle is pushed back). Where F_Q is
    exactly 0 over a band (a null c_P around 0 deg, say) the zero is reported at the band's middle, with
    the band's edges.

    Args:
        ship: a :class:`rudderjax.Ship`; coefficients: one coefficient set (or a per-ukc collection).
        u, v: ship velocities [m/s]; r: yaw rate [rad/s]; n: propeller rate [1/s].
        delta_min_deg, delta_max_deg, step_deg: the scanned range and step [deg].
        torque_model: "2.9", "5.3" (default) or "5.12".

    Returns:
        One dict per zero: ``delta_deg``, ``slope_Nm_per_deg`` (the secant across the zero), ``stable``
        and, for a band, ``band_deg``.
    """
    c = select_coefficients(coefficients)
    d = np.linspace(delta_min_deg, delta_max_deg, int(round((delta_max_deg - delta_min_deg) / step_deg)) + 1)
    q = np.asarray(evaluate(ship, c, u, v, r, n, jnp.deg2rad(d), torque_model=torque_model).F_Q)
    sign = np.sign(q)
    nonzero = np.nonzero(sign)[0]
    zeros = []
    for j, k in zip(nonzero[:-1], nonzero[1:]):
        if sign[j] == sign[k]:
            continue
        slope = (q[k] - q[j]) / (d[k] - d[j])
        zero = {"delta_deg": float(d[j] - q[j] / slope), "slope_Nm_per_deg": float(slope), "stable": bool(slope > 0)}
        if k > j + 2:  # a band of exact zeros between d[j] and d[k]
            zero["delta_deg"] = float(0.5 * (d[j + 1] + d[k - 1]))
            zero["band_deg"] = [float(d[j + 1]), float(d[k - 1])]
        zeros.append(zero)
    return zeros
