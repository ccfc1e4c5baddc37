"""What drives a manoeuvre, and the steering in the loop: rudder orders (tables, heading-triggered
zigzags), the propeller rate in time, and the rudder's motion from a servo or from the steering gear.

Orders are in this package's sign (delta > 0 trailing edge to port, which turns the bow to port);
:func:`side_sign` turns "port" / "starboard" into it. A zigzag reverses its order each time the
heading change reaches the check angle; the reversal times are part of the integration state and are
found inside the step by linear interpolation of the heading, and each reversal is a sigmoid of width
``ramp`` centred on its time, so that the trajectory is differentiable with respect to every
coefficient, including through the times of the reversals.

The rudder moves (static ``steering``):

* ``"servo"``: d delta/dt = max_rate tanh((delta_order - delta) / band), the rate-limited rudder of
  the MMG standard manoeuvres (band 1 deg: the rudder reaches an order at the full rate and settles on
  it with the time constant band / max_rate);
* ``"gear"``: the rudder equation (5.7) with the steering gear of :mod:`rudderjax.steering`, driven by
  the rudder's own torque F_Q at the ship's instantaneous motion (:func:`gear_rates` and the stops
  :func:`gear_stops`: the only places where the two modules meet);
* ``"prescribed"``: delta(t) = the order (a measured rudder angle, for a replay).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._numerics import as_real
from ..steering import RudderOrder, ShipMotion, gear_torques

__all__ = [
    "Manoeuvre", "N_REVERSALS", "STEERING_MODES", "side_sign", "order_at", "propeller_rate_at", "servo_rate", "gear_rates",
    "gear_stops",
]  # fmt: skip

STEERING_MODES = ("servo", "gear", "prescribed")
_NEVER = 1e12  # the time of a zigzag reversal that has not happened [s]


def side_sign(side: str) -> float:
    """+1 for "port", -1 for "starboard": the sign of this package's delta that turns the bow to that side."""
    if side not in ("port", "starboard"):
        raise ValueError(f"side must be 'port' or 'starboard', got {side!r}")
    return 1.0 if side == "port" else -1.0


N_REVERSALS = 8  # zigzag reversals kept by every manoeuvre (a static size: one compiled program for all)


class Manoeuvre(eqx.Module):
    """A rudder order and a propeller-rate schedule (radians, seconds, 1/s; every numeric field traced).

    Zigzags and tables are one type with a traced ``zigzag`` flag, so that a zigzag, a turning circle and
    a crash stop of one ship share one compiled simulation.

    Attributes:
        t_order, delta_order: the order as a table (linear interpolation; held outside) [s], [rad]; for
            a zigzag, added to its orders (a constant offset, 0 unless given; see :meth:`make_zigzag`).
        t_n, n: the propeller rate as a table [s], [1/s].
        zigzag: 1.0 for a heading-triggered zigzag, 0.0 for the table order.
        amplitude: zigzag rudder angle [rad] (> 0); check: heading change that triggers a reversal [rad].
        first: +1 or -1, the sign of the zigzag's first order (see :func:`side_sign`).
        ramp: width of each reversal [s]. At most ``n_reversals`` (static, :data:`N_REVERSALS`) reversals.
    """

    t_order: jax.Array
    delta_order: jax.Array
    t_n: jax.Array
    n: jax.Array
    zigzag: jax.Array
    amplitude: jax.Array
    check: jax.Array
    first: jax.Array
    ramp: jax.Array
    n_reversals: int = eqx.field(static=True, default=N_REVERSALS)

    @classmethod
    def table(cls, t, delta, t_n, n, *, n_reversals: int = N_REVERSALS) -> Manoeuvre:
        """An order delta(t) [rad] and propeller rate n(t) [1/s] from tables (1-D, times increasing)."""
        zero = as_real(0.0)
        return cls(
            as_real(t),
            as_real(delta),
            as_real(t_n),
            as_real(n),
            zero,
            zero,
            zero,
            zero + 1.0,
            zero + 1.0,
            n_reversals=n_reversals,
        )

    @classmethod
    def make_zigzag(cls, amplitude, check, first, n, *, offset=0.0, n_reversals: int = N_REVERSALS, ramp=0.05) -> Manoeuvre:
        """A zigzag of rudder angle ``amplitude`` [rad] reversed at the heading change ``check`` [rad],
        first order of sign ``first`` (+1 port, -1 starboard), at the constant propeller rate n [1/s].

        ``offset`` [rad] is added to every order (first * amplitude + offset, then -first * amplitude +
        offset, ...): a test run about a measured neutral rudder angle delta_0 (the angle that holds the
        test ship straight) is, in this package's port-starboard symmetric hull, the zigzag with
        offset = -delta_0. The default 0 is the standard zigzag."""
        knots = as_real([0.0, 1.0])
        return cls(
            knots,
            knots * 0.0 + as_real(offset),
            knots,
            as_real(n) * jnp.ones(2),
            as_real(1.0),
            as_real(amplitude),
            as_real(check),
            as_real(first),
            as_real(ramp),
            n_reversals=int(n_reversals),
        )

    def initial_reversals(self):
        return jnp.full((self.n_reversals,), _NEVER, dtype=jnp.result_type(float))


def order_at(man: Manoeuvre, t, reversals):
    """The ordered rudder angle [rad] at time t [s], given the zigzag reversal times [s] so far."""
    table = jnp.interp(t, man.t_order, man.delta_order)
    k = jnp.arange(1, man.n_reversals + 1)
    steps = jax.nn.sigmoid((t - reversals) / man.ramp)
    # after the i-th reversal the zigzag order is first * amplitude * (-1)^i: each reversal adds -2 (-1)^(i-1)
    zig = man.first * man.amplitude * (1.0 - 2.0 * jnp.sum((-1.0) ** (k - 1) * steps))
    return jnp.where(man.zigzag > 0.5, zig + table, table)  # a zigzag's table is its constant offset (0 by default)


def propeller_rate_at(man: Manoeuvre, t):
    """The propeller rate n [1/s] at time t [s]."""
    return jnp.interp(t, man.t_n, man.n)


def zigzag_heading(man: Manoeuvre, psi, n_done):
    """The heading change [rad] towards the current order's side (> 0 while the ship turns as ordered),
    whose reaching ``man.check`` triggers the next reversal; ``n_done`` reversals so far."""
    side = man.first * (1.0 - 2.0 * (n_done % 2))  # sign of the current order
    return -side * psi  # delta > 0 turns the bow to port, i.e. psi decreasing


def servo_rate(delta_order, delta, max_rate, band):
    """d delta/dt [rad/s] of the rate-limited servo: max_rate tanh((delta_order - delta)/band)."""
    return max_rate * jnp.tanh((delta_order - delta) / band)


def gear_stops(gear, delta, rate):
    """(delta, rate) after an inelastic contact with the rudder stops at +-``gear.stop`` [rad], applied after
    each step as :func:`rudderjax.steering.simulate` applies them: the rudder is put on the stop and an
    outward rate set to 0."""
    beyond = jnp.abs(delta) > gear.stop
    rate = jnp.where(beyond & (delta * rate > 0), 0.0, rate)
    return jnp.clip(delta, -gear.stop, gear.stop), rate


def gear_rates(mship, coefficients, gear, fail, t, delta, rate, delta_order, u, v, r, n, *, torque_model):
    """(d delta/dt, d rate/dt, F_Q, Q_SG) of the steering gear, the rudder equation (5.7) of
    :func:`rudderjax.steering.gear_torques`, at the ship's instantaneous motion (u, v, r, n).

    The one coupling of the ship and the steering modules: the gear sees the ship's motion as a constant
    :class:`~rudderjax.steering.ShipMotion` and the current order as a constant
    :class:`~rudderjax.steering.RudderOrder`; the torque F_Q is that of the coefficient set given (with
    the ship's wake change).
    """
    motion = ShipMotion.constant(u=u, v=v, r=r, n=n)
    pair = jnp.stack([t, t])
    order = RudderOrder(t=pair, delta=jnp.stack([delta_order, delta_order]), ramp=jnp.ones_like(t))
    g = gear_torques(mship.ship, coefficients, gear, motion, order, fail, t, delta, rate, torque_model=torque_model)
    return rate, g.accel, g.F_Q, g.Q_SG
