"""Integration of the manoeuvring model: classical RK4 with a fixed step in ``jax.lax.scan``, jitted,
``vmap``-able over any leaf (ship coefficients, manoeuvres, start speeds) and differentiable (forward
and reverse mode) with respect to every coefficient.

The state is (x_0, y_0, psi, u, v_m, r, delta, rate): position [m] north and east, heading [rad],
velocities [m/s, m/s, rad/s], rudder angle [rad] (this package's sign) and rate [rad/s]. A zigzag's
reversal times [s] and their count are carried next to it: when the heading crosses the check angle
inside a step, the crossing time is interpolated linearly in the step, and the step is replaced by two,
one to the reversal and one on from it, so that the order is constant inside every step (see
``_simulate``; the saved times of a zigzag are those of the iterations, not all on the grid, and the
state at the start of the iteration that found a reversal can be saved twice). Why RK4
in a scan and not diffrax: docs/guides/manoeuvring.md ("Integrator"), with the measurements.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._numerics import as_real, rk4_step
from ..steering import SteeringGear, no_failure, ship_gear
from .control import STEERING_MODES, Manoeuvre, gear_rates, gear_stops, order_at, propeller_rate_at, servo_rate, zigzag_heading
from .equations import accelerations, ship_forces, wake_coefficients
from .propeller import FourQuadrantThrust, MMGThrust
from .rudder import FourQuadrantRudder, MMGRudder
from .ships import ManoeuvringShip

__all__ = ["Trajectory", "simulate", "SERVO_BAND"]

SERVO_BAND = jnp.deg2rad(1.0)  # rad: the angle error over which the servo's rate saturates


class Trajectory(NamedTuple):
    """A simulated manoeuvre (SI, radians; this package's rudder sign), one entry per saved step.

    Attributes:
        t: time [s]; x, y: position of midship, north and east of the start [m]; psi: heading [rad];
        u, v, r: surge, sway [m/s] and yaw rate [rad/s]; delta: rudder angle [rad]; rate: rudder
        rate [rad/s]; delta_order: ordered angle [rad]; n: propeller rate [1/s];
        X_R, Y_R, N_R: rudder forces on the ship [N, N, N m]; T: thrust [N]; F_Q: stock torque [N m];
        reversals: zigzag reversal times [s] (1e12 where none happened).
    """

    t: jax.Array
    x: jax.Array
    y: jax.Array
    psi: jax.Array
    u: jax.Array
    v: jax.Array
    r: jax.Array
    delta: jax.Array
    rate: jax.Array
    delta_order: jax.Array
    n: jax.Array
    X_R: jax.Array
    Y_R: jax.Array
    N_R: jax.Array
    T: jax.Array
    F_Q: jax.Array
    reversals: jax.Array


def simulate(
    mship: ManoeuvringShip,
    manoeuvre: Manoeuvre,
    *,
    u0=None,
    dt: float,
    n_steps: int,
    save_every: int = 1,
    rudder: FourQuadrantRudder | MMGRudder | None = None,
    propeller: FourQuadrantThrust | MMGThrust | None = None,
    steering: str = "servo",
    gear: SteeringGear | None = None,
    failure=None,
    torque_model: str = "5.3",
) -> Trajectory:
    """Integrate the manoeuvring model from a straight run at ``u0`` (default the approach speed ``mship.U0``).

    Args:
        mship: the ship; manoeuvre: its rudder order and propeller rate (:class:`Manoeuvre`).
        u0: start speed [m/s] (the start is straight: v = r = 0, rudder at the order of t = 0).
        dt: time step [s]; n_steps: number of steps (static); save_every: keep every k-th step (static).
        rudder: the rudder, :class:`~rudderjax.manoeuvring.FourQuadrantRudder` (default; its ``x_form``) or
            an :class:`~rudderjax.manoeuvring.MMGRudder` (the ship's: ``mship.mmg_rudder``).
        propeller: the thrust model, :class:`~rudderjax.manoeuvring.FourQuadrantThrust` (default) or an
            :class:`~rudderjax.manoeuvring.MMGThrust` (the ship's: ``mship.mmg_thrust``).
        steering: "servo", "gear" or "prescribed" (:mod:`~rudderjax.manoeuvring.control`).
        gear: the :class:`rudderjax.steering.SteeringGear` of ``steering="gear"`` (default: the KCS gear
            of :func:`rudderjax.steering.ship_gear`, at ``mship.max_rate``); failure: a steering failure.
        torque_model: of the stock torque F_Q (the four-quadrant rudder's, and the gear's load).

    Returns:
        :class:`Trajectory` with ``n_steps // save_every + 1`` entries.
    """
    if steering not in STEERING_MODES:
        raise ValueError(f"steering must be one of {STEERING_MODES}, got {steering!r}")
    if gear is None:  # the ship's own gear, at the manoeuvre's rudder rate (needs a concrete ship: pass gear= under vmap)
        gear = ship_gear(mship.ship, max_rate=mship.max_rate) if steering == "gear" else SteeringGear()
    u0 = mship.U0 if u0 is None else u0
    rudder = FourQuadrantRudder() if rudder is None else rudder
    propeller = FourQuadrantThrust() if propeller is None else propeller
    return _simulate(
        mship,
        manoeuvre,
        as_real(u0),
        as_real(dt),
        gear,
        no_failure() if failure is None else failure,
        (rudder, propeller),
        n_steps=int(n_steps),
        save_every=int(save_every),
        steering=steering,
        torque_model=torque_model,
    )


def _rhs_and_outputs(mship, man, gear, fail, options, t, y, reversals):
    """dy/dt at time t and the quantities saved with the trajectory."""
    (rudder, propeller), steering, torque_model = options
    _, _, psi, u, v, r, delta, rate = (y[i] for i in range(8))
    n = propeller_rate_at(man, t)
    delta_order = order_at(man, t, reversals)
    delta_used = delta_order if steering == "prescribed" else delta
    f = ship_forces(mship, u, v, r, n, delta_used, rudder=rudder, propeller=propeller, torque_model=torque_model)
    du, dv, dr = accelerations(mship, f.X, f.Y, f.N, u, v, r)
    F_Q = f.F_Q
    if steering == "servo":
        d_delta, d_rate = servo_rate(delta_order, delta, mship.max_rate, SERVO_BAND), jnp.zeros_like(rate)
    elif steering == "gear":
        c = wake_coefficients(mship, f.w_P)
        d_delta, d_rate, F_Q, _ = gear_rates(
            mship, c, gear, fail, t, delta, rate, delta_order, u, v, r, n, torque_model=torque_model
        )
    else:
        d_delta, d_rate = jnp.zeros_like(delta), jnp.zeros_like(rate)
    c, s = jnp.cos(psi), jnp.sin(psi)
    dy = jnp.stack([u * c - v * s, u * s + v * c, r, du, dv, dr, d_delta, d_rate])
    rate_used = rate if steering == "gear" else d_delta
    out = (delta_used, rate_used, delta_order, n, f.X_R, f.Y_R, f.N_R, f.T, F_Q)
    return dy, out


@functools.partial(jax.jit, static_argnames=("n_steps", "save_every", "steering", "torque_model"))
def _simulate(mship, man, u0, dt, gear, fail, components, *, n_steps, save_every, steering, torque_model):
    options = (components, steering, torque_model)

    def active(n_active):
        """Reversal times as the order of a step sees them: the first ``n_active`` long past (so the order
        is the hard, reversed one, constant inside the step), the others not yet happened."""
        past = jnp.arange(man.n_reversals) < n_active
        return jnp.where(past, -reversals0, reversals0)

    def rk4(y, t, h, n_active):
        """One RK4 step of length h from t, with the reversals the step's order sees."""
        seen = active(n_active)
        y1 = rk4_step(lambda t_i, y_i: _rhs_and_outputs(mship, man, gear, fail, options, t_i, y_i, seen)[0], t, y, h)
        if steering == "gear":  # the rudder stops, inelastic, after each step
            y1 = y1.at[6:8].set(jnp.stack(gear_stops(gear, y1[6], y1[7])))
        return y1

    def step(carry, _):
        """One iteration: a step to the next grid time k dt, or (``pending``) to a zigzag reversal found by
        the previous iteration inside that step. A step in which the heading crosses the check angle is not
        taken: the crossing time is interpolated linearly in it and becomes a reversal, and the next two
        iterations step to it (old order) and on to the grid time (new order). The order is thus constant
        inside every step (RK4 keeps its order of accuracy), and the trajectory is a continuous function of
        every coefficient through the reversal times."""
        y, t, k, reversals, n_done, pending = carry
        t_rev = reversals[jnp.maximum(n_done - 1, 0)]
        t_end = jnp.where(pending, t_rev, (k + 1) * dt)
        h = t_end - t
        y1 = rk4(y, t, h, n_done - pending.astype(n_done.dtype))
        on_grid = (~pending).astype(k.dtype)
        if not man.n_reversals:
            return (y1, t_end, k + on_grid, reversals, n_done, pending), None
        crossed, reversals = _reversal(man, y, y1, t, h, n_done, pending, reversals)
        keep = crossed.astype(k.dtype)
        carry = (
            jnp.where(crossed, y, y1),
            jnp.where(crossed, t, t_end),
            k + on_grid * (1 - keep),
            reversals,
            n_done + keep,
            crossed,
        )
        return carry, None

    def block(carry, _):
        y, t, _, _, n_done, pending = carry
        carry, _ = jax.lax.scan(step, carry, None, length=save_every)
        return carry, (y, t, n_done - pending.astype(n_done.dtype))  # the state at the block's start

    zero = jnp.zeros_like(u0)
    reversals0 = man.initial_reversals()
    delta0 = order_at(man, zero, reversals0) if steering == "prescribed" else zero
    y0 = jnp.stack([zero, zero, zero, u0, zero, zero, delta0, zero])
    n_saved = n_steps // save_every
    # n_saved + 1 blocks of save_every iterations, each saving its first state; a zigzag spends two
    # iterations more per reversal (see step), so its saved times are not all on the grid
    carry0 = (y0, zero, jnp.asarray(0), reversals0, jnp.asarray(0), jnp.asarray(False))
    (_, _, _, reversals, _, _), (ys, t, n_active) = jax.lax.scan(block, carry0, None, length=n_saved + 1)

    # The saved quantities, from the saved states after the integration (the loop computes only dy/dt, so
    # that what it does not need, e.g. the stock torque of a servo-driven rudder, is not computed in it).
    def outputs(t_i, y_i, n_i):
        return _rhs_and_outputs(mship, man, gear, fail, options, t_i, y_i, active(n_i))[1]

    delta_used, rate, delta_order, n, X_R, Y_R, N_R, T, F_Q = jax.vmap(outputs)(t, ys, n_active)
    x, y, psi, u, v, r = (ys[:, i] for i in range(6))
    return Trajectory(t, x, y, psi, u, v, r, delta_used, rate, delta_order, n, X_R, Y_R, N_R, T, F_Q, reversals)


def _reversal(man, y, y1, t, h, n_done, pending, reversals):
    """(whether the heading crossed the check angle in the step from ``y`` to ``y1``, the reversal times
    with the crossing's, linearly interpolated in the step, added)."""
    h0, h1 = zigzag_heading(man, y[2], n_done), zigzag_heading(man, y1[2], n_done)
    crossed = (h0 < man.check) & (h1 >= man.check) & (n_done < man.n_reversals) & (man.zigzag > 0.5) & ~pending
    frac = jnp.clip((man.check - h0) / jnp.where(crossed, h1 - h0, 1.0), 0.0, 1.0)
    return crossed, jnp.where(crossed & (jnp.arange(man.n_reversals) == n_done), t + frac * h, reversals)
