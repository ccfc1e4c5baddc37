"""What drives a steering run (sec. 5.3.2): the prescribed ship motion, the rudder order, the gear failure.

All three are pytrees whose numeric fields are traced leaves, so ``jax.vmap`` and ``jax.grad`` go
through switching times, ordered angles and failure times. Each change in time is a smooth step (a
sigmoid of width ``ramp``), so that a run is differentiable with respect to when it happens.

Failures (sec. 5.3.2) switch on at ``t_fail``: "no piston action" (f_rate = 0: the rudder is held where
it is), "half of the pistons" (f_rate = 1/2: half the rate), "loss of oil pressure" (f_torque = 0:
Q_SG = 0, the free-running rudder (5.10)). Radians and SI inside; the order builders take degrees.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._numerics import as_real

__all__ = [
    "ShipMotion",
    "RudderOrder",
    "step_order",
    "table_order",
    "zigzag_order",
    "Failure",
    "failure",
    "no_failure",
    "frozen",
    "half_pistons",
    "oil_loss",
]


class ShipMotion(eqx.Module):
    """A prescribed ship motion: u, v [m/s], r [rad/s], n [1/s] at times t [s], linearly interpolated.

    Outside [t[0], t[-1]] the end values hold. Build with :meth:`constant` or :meth:`history`.
    """

    t: jax.Array
    u: jax.Array
    v: jax.Array
    r: jax.Array
    n: jax.Array

    @classmethod
    def constant(cls, *, u, n, v=0.0, r=0.0) -> ShipMotion:
        """A steady motion (u, v [m/s], r [rad/s], n [1/s]), e.g. straight ahead at the approach condition."""
        two = jnp.ones(2, dtype=jnp.result_type(float))
        return cls(t=as_real([0.0, 1.0]), u=as_real(u) * two, v=as_real(v) * two, r=as_real(r) * two, n=as_real(n) * two)

    @classmethod
    def history(cls, t, *, u, n, v=0.0, r=0.0) -> ShipMotion:
        """A time history: ``t`` [s] increasing, u, v, n, r arrays on it (or scalars, held constant)."""
        t = as_real(t)
        if t.ndim != 1 or t.size < 2:
            raise ValueError("ShipMotion.history: t must be a 1-D array of at least 2 times")
        if not isinstance(t, jax.core.Tracer) and not bool(jnp.all(jnp.diff(t) > 0)):
            raise ValueError("ShipMotion.history: t must be strictly increasing")

        def on_t(x):
            return jnp.broadcast_to(as_real(x), t.shape)

        return cls(t=t, u=on_t(u), v=on_t(v), r=on_t(r), n=on_t(n))

    def at(self, t):
        """(u, v, r, n) at time t [s]."""
        return tuple(jnp.interp(t, self.t, x) for x in (self.u, self.v, self.r, self.n))


class RudderOrder(eqx.Module):
    """The ordered rudder angle: ``delta[0]`` at first, then ``delta[i]`` from time ``t[i]`` on (i >= 1).

    Each change is a smooth step (a sigmoid of width ``ramp`` centred on ``t[i]``), so the order is
    differentiable with respect to its times and angles. Build with :func:`step_order`,
    :func:`table_order` or :func:`zigzag_order` (degrees) or directly (radians).

    Attributes:
        t: switching times [s], increasing; ``t[0]`` is the start and is not used.
        delta: ordered angles [rad].
        ramp: width of each step [s].
    """

    t: jax.Array
    delta: jax.Array
    ramp: jax.Array

    def at(self, t):
        """The ordered angle [rad] at time t [s]."""
        steps = jax.nn.sigmoid((t - self.t[1:]) / self.ramp)
        return self.delta[0] + jnp.sum(jnp.diff(self.delta) * steps)


def table_order(t, delta_deg, *, ramp=0.05) -> RudderOrder:
    """A rudder order from a table: ``delta_deg[i]`` [deg] from time ``t[i]`` [s] on (``delta_deg[0]`` at first)."""
    t, delta = as_real(t), jnp.deg2rad(as_real(delta_deg))
    if t.shape != delta.shape or t.ndim != 1 or t.size < 1:
        raise ValueError("table_order: t and delta_deg must be 1-D arrays of the same length")
    if t.size == 1:
        t, delta = jnp.concatenate([t, t]), jnp.concatenate([delta, delta])
    return RudderOrder(t=t, delta=delta, ramp=as_real(ramp))


def step_order(delta_deg, *, t_step=0.0, initial_deg=0.0, ramp=0.05) -> RudderOrder:
    """A step of the ordered angle from ``initial_deg`` to ``delta_deg`` [deg] at ``t_step`` [s]."""
    return table_order([t_step, t_step], [initial_deg, delta_deg], ramp=ramp)


def zigzag_order(amplitude_deg=10.0, *, half_period=25.0, n_orders=5, t_first=1.0, ramp=0.05) -> RudderOrder:
    """A zigzag-like order for a prescribed (straight-line) motion: +A at ``t_first``, then -A, +A, ...

    With the ship motion prescribed there is no heading to switch on, so the order alternates every
    ``half_period`` [s] (a stand-in for the heading-triggered switches of a real zigzag test).
    """
    times = [0.0] + [t_first + k * half_period for k in range(n_orders)]
    angles = [0.0] + [amplitude_deg * (-1.0) ** k for k in range(n_orders)]
    return table_order(times, angles, ramp=ramp)


class Failure(eqx.Module):
    """A steering-gear failure from time ``t_fail`` on (sec. 5.3.2); all leaves traced, so vmap over them.

    Attributes:
        t_fail: failure time [s] (centre of the sigmoid switch).
        rate_factor: factor on the maximum rate after the failure [-] (0 frozen, 1/2 half pistons).
        torque_factor: factor on the available torque after the failure [-] (0: oil pressure lost).
        ramp: width of the switch [s].
    """

    t_fail: jax.Array
    rate_factor: jax.Array
    torque_factor: jax.Array
    ramp: jax.Array

    def factors(self, t):
        """(rate factor, torque factor) at time t [s]."""
        s = jax.nn.sigmoid((t - self.t_fail) / self.ramp)
        return 1.0 + (self.rate_factor - 1.0) * s, 1.0 + (self.torque_factor - 1.0) * s


# (rate factor, torque factor) after each failure of sec. 5.3.2
_FAILURES = {"none": (1.0, 1.0), "frozen": (0.0, 1.0), "half-pistons": (0.5, 1.0), "oil-loss": (1.0, 0.0)}


def failure(kind: str, t_fail=0.0, *, ramp=0.05) -> Failure:
    """A failure by name: "none", "frozen" (no piston action), "half-pistons", "oil-loss"; at ``t_fail`` [s]."""
    if kind not in _FAILURES:
        raise ValueError(f"failure must be one of {sorted(_FAILURES)}, got {kind!r}")
    rate, torque = _FAILURES[kind]
    return Failure(t_fail=as_real(t_fail), rate_factor=as_real(rate), torque_factor=as_real(torque), ramp=as_real(ramp))


def no_failure() -> Failure:
    """No failure: the gear works throughout."""
    return failure("none")


def frozen(t_fail, *, ramp=0.05) -> Failure:
    """No piston action from ``t_fail`` [s]: the gear holds the rudder where it is (rate 0)."""
    return failure("frozen", t_fail, ramp=ramp)


def half_pistons(t_fail, *, ramp=0.05) -> Failure:
    """Half of the pistons work from ``t_fail`` [s]: half the maximum rudder rate."""
    return failure("half-pistons", t_fail, ramp=ramp)


def oil_loss(t_fail, *, ramp=0.05) -> Failure:
    """Loss of oil pressure from ``t_fail`` [s]: Q_SG = 0, the free-running rudder (5.10)."""
    return failure("oil-loss", t_fail, ramp=ramp)
