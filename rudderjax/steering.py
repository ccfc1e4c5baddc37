"""The steering engine: the rudder equation (5.7) driven by a steering gear, with failures, sec. 5.3.

The rudder angle obeys (5.7), written as the first-order system of sec. 5.3.2 (a_1 = delta, a_2 = rate)::

    d delta / dt = rate
    d rate  / dt = (Q_SG - F_Q - Q_damp - Q_fric) / I_ZZ,rudder            (5.7), (5.10) when Q_SG = 0
    I_ZZ,rudder  = m_rudder r_stock^2 (+ added inertia, default 0)          (5.11)

F_Q is the model's own torque (:func:`rudderjax.evaluate`, positive when it acts to reduce delta). The
gear cannot give more than its available torque

    Q_avail(delta) = Q_SG,max cos^p(delta),  p = 1 piston (5.8), 0 rotary vane (5.9), 2 ram (5.4)

and the rudder moves no faster than the maximum rudder rate. The gear is modelled as what a
positive-displacement hydraulic drive is, a **rate servo with a torque limit** (smooth, so that
``jax.grad`` goes through every run):

    rate_cmd = f_rate(t) max_rate tanh((delta_order - delta) / delta_band)     smooth rate limit
    Q_need   = F_Q + Q_damp + Q_fric + I (rate_cmd - rate) / tau                torque for that rate
    Q_SG     = smooth_clip(Q_need, +-f_torque(t) Q_avail(delta))               relief-valve limit

Where the gear has torque to spare the rudder follows ``rate_cmd`` with the lag ``tau`` (so a large
order is executed at exactly ``max_rate``, and the order is approached with the time constant
``delta_band / max_rate``); where it has not, Q_SG = +-Q_avail and (5.7) decides (a slower rudder, a
rudder held off or driven back by the water). ``smooth_clip`` differs from a hard clip by less than
``torque_width * Q_max * exp(-distance / width)``.

Failures (sec. 5.3.2) switch on at a traced time ``t_fail`` with a smooth (sigmoid) ramp: "no piston
action" (f_rate = 0: the rudder is held where it is), "half of the pistons" (f_rate = 1/2: half the
rate), "loss of oil pressure" (f_torque = 0: Q_SG = 0, the free-running rudder (5.10)).

Water and bearings add, as documented parameters of :class:`SteeringGear`:

    Q_damp = (damping + pitch_damping 1/2 rho A_R c^2 V_R) rate      rotational damping in water
    Q_fric = friction_arm |F_R| tanh(rate / friction_rate)            bearing friction (smooth Coulomb)

The integrator is a fixed-step classical Runge-Kutta (RK4) in ``jax.lax.scan``: see :func:`simulate`.
Radians and SI inside; the ``*_deg`` helpers and :func:`steer_case` are the edges.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import tomllib
from pathlib import Path
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._misc import safe_norm
from .model import evaluate, select_coefficients
from .ship import Ship, load_ship

__all__ = [
    "GEAR_TYPES",
    "SteeringGear",
    "default_gear",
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
    "GearTorques",
    "SteeringRun",
    "gear_torques",
    "simulate",
    "crossing_time",
    "torque_free_angles",
    "full_speed_condition",
    "IMOResult",
    "imo_check",
    "MinTorque",
    "min_passing_torque",
    "steer_case",
]

#: Exponent p of cos(delta) in the available torque, per gear type: (5.9), (5.8), (5.4).
GEAR_TYPES = {"rotary-vane": 0, "piston": 1, "ram": 2}

# The KCS example of sec. 5.3.3 (full scale, L_pp = 230 m, sea water).
_DEFAULT_MAX_RATE = math.radians(65.0 / 28.0)  # rad/s
_DEFAULT_FRICTION_RATE = math.radians(0.25)  # rad/s
_DEFAULT_DELTA_BAND = math.radians(1.0)  # rad
_KCS_L_PP = 230.0
_KCS_RHO = 1025.0
_KCS_FULL_SPEED = 12.35  # m/s, 24 knots
_KCS_ONE_MINUS_W_T = 0.645
_KCS_J_SELF_PROPULSION = 0.7


def _real(x):
    return jnp.asarray(x, dtype=jnp.result_type(float))


# --------------------------------------------------------------------------------------------- gear


class SteeringGear(eqx.Module):
    """Steering gear and rudder-stock parameters (SI, radians). Every numeric field is a traced leaf.

    Defaults are the KCS example of sec. 5.3.3 at full scale; see ``docs/steering.md`` for where each
    comes from.

    Attributes:
        cos_power: the gear type as the power p of cos(delta) in the available torque: 1 piston (5.8),
            0 rotary vane (5.9), 2 ram (5.4). A traced leaf (not a static name), so that every gear type
            shares one compiled simulation and a batch may mix them; build with ``SteeringGear("ram")``.
        Q_max: maximum steering torque Q_SG,max [N m] (default 1000 kNm, sec. 5.3.3).
        max_rate: maximum rudder rate [rad/s] (default 65 deg in 28 s = 2.32 deg/s).
        m_rudder: rudder mass [kg] (36.64 t: volume 36.64 m^3 at 1000 kg/m^3, sec. 5.3.3).
        r_stock: radius of inertia about the stock [m] (1.625 m), so I = m r^2 = 96,752 kg m^2 (5.11; the
            paper prints 96,748).
        added_inertia: hydrodynamic added moment of inertia [kg m^2] (default 0, as the paper).
        damping: constant linear rotational damping [N m s/rad] (default 0).
        pitch_damping: dimensionless pitch-rate damping C_q in C_q 1/2 rho A_R c^2 V_R rate [-]
            (default 0.37 = C_L,alpha / 8: quasi-steady thin-aerofoil theory about a quarter-chord stock,
            scaled by the lift slope 2.98 /rad of the aspect-ratio-1.8 rudder).
        friction_arm: bearing friction torque per unit rudder force, mu r_bearing [m] (default 0).
        friction_rate: rate [rad/s] over which the Coulomb friction is smoothed (tanh) (0.25 deg/s).
        tau: time constant of the rate servo [s] (default 0.05 s).
        delta_band: proportional band of the angle error [rad] (default 1 deg).
        torque_width: width of the smooth torque saturation, as a fraction of Q_max [-] (0.01).
    """

    Q_max: jax.Array
    max_rate: jax.Array
    m_rudder: jax.Array
    r_stock: jax.Array
    added_inertia: jax.Array
    damping: jax.Array
    pitch_damping: jax.Array
    friction_arm: jax.Array
    friction_rate: jax.Array
    tau: jax.Array
    delta_band: jax.Array
    torque_width: jax.Array
    cos_power: jax.Array

    def __init__(
        self,
        gear: str = "piston",
        *,
        Q_max=1.0e6,
        max_rate=_DEFAULT_MAX_RATE,
        m_rudder=36_640.0,
        r_stock=1.625,
        added_inertia=0.0,
        damping=0.0,
        pitch_damping=0.3725,
        friction_arm=0.0,
        friction_rate=_DEFAULT_FRICTION_RATE,
        tau=0.05,
        delta_band=_DEFAULT_DELTA_BAND,
        torque_width=0.01,
    ):
        if gear not in GEAR_TYPES:
            raise ValueError(f"gear must be one of {sorted(GEAR_TYPES)}, got {gear!r}")
        self.cos_power = _real(GEAR_TYPES[gear])
        self.Q_max = _real(Q_max)
        self.max_rate = _real(max_rate)
        self.m_rudder = _real(m_rudder)
        self.r_stock = _real(r_stock)
        self.added_inertia = _real(added_inertia)
        self.damping = _real(damping)
        self.pitch_damping = _real(pitch_damping)
        self.friction_arm = _real(friction_arm)
        self.friction_rate = _real(friction_rate)
        self.tau = _real(tau)
        self.delta_band = _real(delta_band)
        self.torque_width = _real(torque_width)

    @property
    def inertia(self):
        """I_ZZ,rudder = m_rudder r_stock^2 (5.11) plus the added inertia [kg m^2]."""
        return self.m_rudder * self.r_stock**2 + self.added_inertia

    @property
    def gear(self) -> str:
        """The gear type's name (needs a concrete ``cos_power``)."""
        p = float(self.cos_power)
        return next(name for name, q in GEAR_TYPES.items() if q == p)

    def available_torque(self, delta):
        """Q_SG,max cos^p(delta) [N m]: piston (5.8), rotary vane (5.9), ram (5.4).

        cos^p is written as the quadratic in cos(delta) through p = 0, 1, 2 (Lagrange weights in p), which
        is exact at those p, has no power of a negative number, and is smooth in every leaf. Beyond
        |delta| = 90 deg the cosine is taken as 0 (a tiller or ram drive has no lever left there).
        """
        p, c = self.cos_power, jnp.maximum(jnp.cos(delta), 0.0)
        w0, w1, w2 = 0.5 * (p - 1.0) * (p - 2.0), -p * (p - 2.0), 0.5 * p * (p - 1.0)
        return self.Q_max * (w0 + w1 * c + w2 * c * c)


def default_gear(gear: str = "piston", *, ship: Ship | None = None, **overrides) -> SteeringGear:
    """The KCS gear of sec. 5.3.3, Froude-scaled to ``ship`` (default: full scale, L_pp = 230 m).

    With lambda = 230 m / L_pp and k = rho / 1025 kg/m^3: torques scale with k lambda^-4, inertia with
    k lambda^-5, lengths with 1/lambda, rates with sqrt(lambda), times with 1/sqrt(lambda). ``overrides``
    (SI, at the ship's scale) replace fields after scaling, e.g. ``Q_max=1e5``.
    """
    base = SteeringGear(gear)
    if ship is not None:
        lam = _KCS_L_PP / float(ship.L_pp)
        k = float(ship.rho) / _KCS_RHO
        base = SteeringGear(
            gear,
            Q_max=float(base.Q_max) * k * lam**-4,
            max_rate=float(base.max_rate) * lam**0.5,
            m_rudder=float(base.m_rudder) * k * lam**-3,
            r_stock=float(base.r_stock) / lam,
            added_inertia=float(base.added_inertia) * k * lam**-5,
            damping=float(base.damping) * k * lam**-4.5,
            pitch_damping=float(base.pitch_damping),
            friction_arm=float(base.friction_arm) / lam,
            friction_rate=float(base.friction_rate) * lam**0.5,
            tau=float(base.tau) / lam**0.5,
            delta_band=float(base.delta_band),
            torque_width=float(base.torque_width),
        )
    if not overrides:
        return base
    fields = {
        name: getattr(base, name)
        for name in (
            "Q_max max_rate m_rudder r_stock added_inertia damping pitch_damping friction_arm friction_rate "
            "tau delta_band torque_width"
        ).split()
    }
    unknown = set(overrides) - set(fields)
    if unknown:
        raise ValueError(f"unknown SteeringGear field(s) {sorted(unknown)}")
    fields.update(overrides)
    return SteeringGear(gear, **fields)


# ------------------------------------------------------------------------------------------ inputs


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
        return cls(t=_real([0.0, 1.0]), u=_real(u) * two, v=_real(v) * two, r=_real(r) * two, n=_real(n) * two)

    @classmethod
    def history(cls, t, *, u, n, v=0.0, r=0.0) -> ShipMotion:
        """A time history: ``t`` [s] increasing, u, v, n, r arrays on it (or scalars, held constant)."""
        t = _real(t)
        if t.ndim != 1 or t.size < 2:
            raise ValueError("ShipMotion.history: t must be a 1-D array of at least 2 times")
        if not isinstance(t, jax.core.Tracer) and not bool(jnp.all(jnp.diff(t) > 0)):
            raise ValueError("ShipMotion.history: t must be strictly increasing")

        def on_t(x):
            return jnp.broadcast_to(_real(x), t.shape)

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
    t, delta = _real(t), jnp.deg2rad(_real(delta_deg))
    if t.shape != delta.shape or t.ndim != 1 or t.size < 1:
        raise ValueError("table_order: t and delta_deg must be 1-D arrays of the same length")
    if t.size == 1:
        t, delta = jnp.concatenate([t, t]), jnp.concatenate([delta, delta])
    return RudderOrder(t=t, delta=delta, ramp=_real(ramp))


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


_FAILURES = {"none": (1.0, 1.0), "frozen": (0.0, 1.0), "half-pistons": (0.5, 1.0), "oil-loss": (1.0, 0.0)}


def failure(kind: str, t_fail=0.0, *, ramp=0.05) -> Failure:
    """A failure by name: "none", "frozen" (no piston action), "half-pistons", "oil-loss"; at ``t_fail`` [s]."""
    if kind not in _FAILURES:
        raise ValueError(f"failure must be one of {sorted(_FAILURES)}, got {kind!r}")
    rate, torque = _FAILURES[kind]
    return Failure(t_fail=_real(t_fail), rate_factor=_real(rate), torque_factor=_real(torque), ramp=_real(ramp))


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


# -------------------------------------------------------------------------------------- dynamics


class GearTorques(NamedTuple):
    """The torques on the rudder stock at one instant [N m] and what produced them.

    Attributes:
        accel: rudder acceleration [rad/s^2], (5.7).
        Q_SG: steering gear torque; F_Q: hydrodynamic torque (positive reduces delta);
        Q_damp: rotational damping; Q_fric: bearing friction; Q_avail: available gear torque [N m].
        delta_order: ordered angle [rad]; rate_cmd: the servo's rate command [rad/s].
    """

    accel: jax.Array
    Q_SG: jax.Array
    F_Q: jax.Array
    Q_damp: jax.Array
    Q_fric: jax.Array
    Q_avail: jax.Array
    delta_order: jax.Array
    rate_cmd: jax.Array


def _smooth_clip(x, limit, width):
    """clip(x, -limit, limit) with softplus corners of ``width``; exactly 0 when limit = 0."""
    return x - width * jax.nn.softplus((x - limit) / width) + width * jax.nn.softplus((-limit - x) / width)


def gear_torques(
    ship: Ship, coefficients, gear: SteeringGear, motion: ShipMotion, order: RudderOrder, fail: Failure, t, delta, rate,
    *, torque_model: str = "5.3",
) -> GearTorques:  # fmt: skip
    """The right-hand side of (5.7) at time t [s], rudder angle delta [rad] and rate [rad/s].

    See the module docstring for the servo, the torque limit (5.4), (5.8), (5.9), the failures and
    the damping and friction torques. ``coefficients`` is one :class:`rudderjax.Coefficients` set.
    """
    u, v, r, n = motion.at(t)
    f = evaluate(ship, coefficients, u, v, r, n, delta, torque_model=torque_model)
    I = gear.inertia
    q = 0.5 * ship.rho * ship.rudder.A_R * ship.rudder.chord**2
    Q_damp = (gear.damping + gear.pitch_damping * q * f.flow_y.V_R) * rate
    Q_fric = gear.friction_arm * safe_norm(f.F_X, f.F_Y) * jnp.tanh(rate / gear.friction_rate)
    rate_factor, torque_factor = fail.factors(t)
    delta_order = order.at(t)
    rate_cmd = rate_factor * gear.max_rate * jnp.tanh((delta_order - delta) / gear.delta_band)
    Q_need = f.F_Q + Q_damp + Q_fric + I * (rate_cmd - rate) / gear.tau
    Q_avail = gear.available_torque(delta)
    width = jnp.maximum(gear.torque_width * gear.Q_max, 1e-6)  # N m; keeps Q_max = 0 finite
    Q_SG = _smooth_clip(Q_need, torque_factor * Q_avail, width)
    accel = (Q_SG - f.F_Q - Q_damp - Q_fric) / I
    return GearTorques(accel, Q_SG, f.F_Q, Q_damp, Q_fric, Q_avail, delta_order, rate_cmd)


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
    coefficients; its error at the default ``dt`` is measured in ``docs/steering.md``. Keep
    ``dt`` below about ``2 tau`` (the servo's own time scale) for stability.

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
        ship, select_coefficients(coefficients), gear, motion, order, no_failure() if fail is None else fail,
        _real(delta0), _real(rate0), _real(t0), _real(dt), n_steps=int(n_steps), save_every=int(save_every),
        torque_model=torque_model,
    )  # fmt: skip


@functools.partial(jax.jit, static_argnames=("n_steps", "save_every", "torque_model"))
def _simulate(
    ship, coefficients, gear, motion, order, fail, delta0, rate0, t0, dt, *, n_steps, save_every, torque_model
):  # fmt: skip
    """:func:`simulate`, compiled once per static configuration."""

    def torques_at(t, y):
        return gear_torques(ship, coefficients, gear, motion, order, fail, t, y[0], y[1], torque_model=torque_model)

    def rhs(t, y):
        return jnp.stack([y[1], torques_at(t, y).accel])

    # Classical RK4: stage i is evaluated at y + c_i dt k_(i-1) and weighted by b_i. The stages run in
    # a scan of their own so that the model appears once in the compiled program (compile time).
    c_stage = _real([0.0, 0.5, 0.5, 1.0])
    b_stage = _real([1.0, 2.0, 2.0, 1.0]) / 6.0

    def rk4(y, k):
        t = t0 + k * dt

        def stage(carry, cb):
            k_prev, acc = carry
            ci, bi = cb
            k_i = rhs(t + ci * dt, y + ci * dt * k_prev)
            return (k_i, acc + bi * k_i), None

        (_, acc), _ = jax.lax.scan(stage, (jnp.zeros_like(y), jnp.zeros_like(y)), (c_stage, b_stage))
        return y + dt * acc, None

    def block(y, j):
        y, _ = jax.lax.scan(rk4, y, j * save_every + jnp.arange(save_every))
        return y, y

    y0 = jnp.stack([delta0, rate0])
    n_saved = n_steps // save_every
    _, ys = jax.lax.scan(block, y0, jnp.arange(n_saved))
    ys = jnp.concatenate([y0[None], ys])
    t = t0 + dt * save_every * jnp.arange(n_saved + 1)
    diag = jax.vmap(torques_at)(t, ys)
    return SteeringRun(
        t=t, delta=ys[:, 0], rate=ys[:, 1], delta_order=diag.delta_order, Q_SG=diag.Q_SG, F_Q=diag.F_Q,
        Q_avail=diag.Q_avail,
    )  # fmt: skip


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


# ------------------------------------------------------------------------------- the torque zeros


def torque_free_angles(
    ship: Ship, coefficients, *, u, n, v=0.0, r=0.0, delta_min_deg=-180.0, delta_max_deg=180.0, step_deg=0.01,
    torque_model: str = "5.3",
) -> list[dict]:  # fmt: skip
    """The zeros of the model's F_Q(delta) at one ship motion: where the free-running rudder (5.10) can rest.

    Scans [delta_min_deg, delta_max_deg] at ``step_deg`` (the whole circle by default: the package models
    no rudder stops) and interpolates each sign change. A zero is stable when dF_Q/d delta > 0 (F_Q > 0
    reduces delta, so a larger angle is pushed back). Where F_Q is exactly 0 over a band (a null c_P
    around 0 deg, say) the zero is reported at the band's middle, with the band's edges.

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


# ------------------------------------------------------------------------------ the IMO check


def full_speed_condition(
    ship: Ship, *, speed=None, J=_KCS_J_SELF_PROPULSION, one_minus_w_T=_KCS_ONE_MINUS_W_T
) -> tuple[float, float]:
    """Full-speed (u [m/s], n [1/s]) for the IMO check: n = u (1 - w_T) / (J D_P) at self-propulsion.

    Default speed: the KCS service speed of 24 knots = 12.35 m/s, Froude-scaled to the ship's L_pp;
    J = 0.7 near the KP505 self-propulsion point and 1 - w_T = 0.645 (the MMG value). For the
    full-scale KCS: n = 12.35 * 0.645 / (0.7 * 7.9) = 1.4405 1/s = 86.4 rpm.
    """
    u = _KCS_FULL_SPEED * math.sqrt(float(ship.L_pp) / _KCS_L_PP) if speed is None else float(speed)
    return u, u * one_minus_w_T / (J * float(ship.propeller.D_P))


class IMOResult(NamedTuple):
    """The IMO / classification check of the steering gear (SOLAS II-1/29) for one or both sides.

    Attributes:
        time_35_to_30: time from the hard-over order until the rudder passes 30 deg on the other side [s]
            (inf if it never does).
        reaches_35: whether the rudder reaches 35 deg on the other side (within ``tol_deg``) and rests.
        passes: time <= 28 s and reaches_35.
        final_delta: rudder angle at the end of the run [rad].
        t, delta: the run itself, time [s] and rudder angle [rad] (last axis: time).
    """

    time_35_to_30: jax.Array
    reaches_35: jax.Array
    passes: jax.Array
    final_delta: jax.Array
    t: jax.Array
    delta: jax.Array


class _IMOSetup(NamedTuple):
    """The numbers of an IMO run (SI, radians), traced."""

    u: jax.Array
    n: jax.Array
    hard_over: jax.Array
    target: jax.Array
    limit: jax.Array
    tol: jax.Array
    dt: jax.Array


def _imo_one(ship, c, gear, side, p: _IMOSetup, n_steps, torque_model) -> IMOResult:
    motion = ShipMotion.constant(u=p.u, n=p.n)
    start = side * p.hard_over
    order = RudderOrder(t=jnp.zeros(2, dtype=start.dtype), delta=jnp.stack([start, -start]), ramp=_real(0.05))
    run = simulate(
        ship, c, gear, motion, order, no_failure(), delta0=start, dt=p.dt, n_steps=n_steps, save_every=1,
        torque_model=torque_model,
    )  # fmt: skip
    t30 = crossing_time(run.t, run.delta, -side * p.target)
    reaches = (jnp.abs(run.delta[-1] + start) < p.tol) & (jnp.abs(run.rate[-1]) < 0.1 * gear.max_rate)
    return IMOResult(t30, reaches, (t30 <= p.limit) & reaches, run.delta[-1], run.t, run.delta)


_IMO_STATIC = ("n_steps", "torque_model")


@functools.partial(jax.jit, static_argnames=_IMO_STATIC)
def _imo_sides(ship, c, gear, sides, p, *, n_steps, torque_model) -> IMOResult:
    return jax.vmap(lambda side: _imo_one(ship, c, gear, side, p, n_steps, torque_model))(sides)


@functools.partial(jax.jit, static_argnames=_IMO_STATIC)
def _imo_torques(ship, c, gear, Qs, sides, p, *, n_steps, torque_model) -> IMOResult:
    def one(Q):
        g = eqx.tree_at(lambda x: x.Q_max, gear, Q)
        return jax.vmap(lambda side: _imo_one(ship, c, g, side, p, n_steps, torque_model))(sides)

    return jax.vmap(one)(Qs)


@functools.partial(jax.jit, static_argnames=_IMO_STATIC)
def _imo_time_and_grad(ship, c, gear, Q, sides, p, *, n_steps, torque_model):
    def slowest(Q):
        g = eqx.tree_at(lambda x: x.Q_max, gear, Q)
        return jnp.max(jax.vmap(lambda side: _imo_one(ship, c, g, side, p, n_steps, torque_model))(sides).time_35_to_30)

    return jax.value_and_grad(slowest)(Q)


def _imo_setup(u, n, hard_over_deg, target_deg, limit_s, tol_deg, dt) -> _IMOSetup:
    return _IMOSetup(
        u=_real(u), n=_real(n), hard_over=jnp.deg2rad(_real(hard_over_deg)), target=jnp.deg2rad(_real(target_deg)),
        limit=_real(limit_s), tol=jnp.deg2rad(_real(tol_deg)), dt=_real(dt),
    )  # fmt: skip


def imo_check(
    ship: Ship,
    coefficients,
    gear: SteeringGear,
    *,
    u,
    n,
    sides=(1.0, -1.0),
    hard_over_deg=35.0,
    target_deg=30.0,
    limit_s=28.0,
    tol_deg=0.5,
    duration=40.0,
    dt=0.01,
    Q_max=None,
    torque_model: str = "5.3",
) -> IMOResult:
    """The IMO check at full speed (u [m/s], n [1/s], straight ahead): 35 deg -> 30 deg other side in <= 28 s.

    For each side in ``sides`` (+1: from +35 deg to -30 deg, -1: the mirror) the rudder starts at rest at
    hard over, is ordered hard over to the other side at t = 0 and is run for ``duration`` [s] (long
    enough to see whether it reaches and holds 35 deg on the other side, within ``tol_deg``). Batched
    over the sides with ``jax.vmap``; for ``jax.grad`` of the time see :func:`min_passing_torque`.
    ``Q_max`` [N m], a 1-D array, runs the check for each of these torques at once (``jax.vmap``).

    Returns:
        :class:`IMOResult` with a leading axis over ``sides`` (after one over ``Q_max`` if given).
    """
    p = _imo_setup(u, n, hard_over_deg, target_deg, limit_s, tol_deg, dt)
    kw = dict(n_steps=int(round(duration / dt)), torque_model=torque_model)
    c = select_coefficients(coefficients)
    if Q_max is not None:
        return _imo_torques(ship, c, gear, _real(Q_max), _real(sides), p, **kw)
    return _imo_sides(ship, c, gear, _real(sides), p, **kw)


class MinTorque(NamedTuple):
    """The least Q_SG,max that passes the IMO check.

    Attributes:
        Q_min: least passing maximum torque [N m] (nan if none in the bracket passes).
        bracket: (largest failing, smallest passing) torque after the search [N m].
        time_at_Q_min: the 35 -> 30 time at Q_min [s] (the slower side).
        dtime_dQ: d(time)/d(Q_SG,max) at Q_min [s/(N m)], by ``jax.grad`` through the run.
        binding: "time" (the 28 s limit decides), "reach" (reaching 35 deg decides), "threshold" (the
            rudder only just gets past the torque peak) or "none" (no torque in the bracket passes).
    """

    Q_min: float
    bracket: tuple[float, float]
    time_at_Q_min: float
    dtime_dQ: float
    binding: str


def min_passing_torque(
    ship: Ship,
    coefficients,
    gear: SteeringGear,
    *,
    u,
    n,
    Q_lo=0.0,
    Q_hi=10.0e6,
    points=12,
    rounds=3,
    newton_steps=8,
    time_tol=1e-6,
    rel_tol=1e-5,
    sides=(1.0, -1.0),
    hard_over_deg=35.0,
    target_deg=30.0,
    limit_s=28.0,
    tol_deg=0.5,
    duration=40.0,
    dt=0.01,
    torque_model: str = "5.3",
) -> MinTorque:
    """The least Q_SG,max [N m] that passes :func:`imo_check`: a batched bisection, then safeguarded Newton.

    Each of ``rounds`` rounds runs the check at ``points`` torques spread over the bracket (its upper
    end included) at once (``jax.vmap``) and keeps the interval between the largest failing and the
    smallest passing one (passing is assumed monotone in Q_SG,max). If the 28 s limit is what fails at
    the bracket's low end, Newton steps on time(Q) - 28 s follow, with d time / d Q from ``jax.grad``
    through the simulation; a step that leaves the bracket is replaced by a bisection step. The result
    is the root of time(Q) = 28 s, taken on its passing side: time = 28 s - ``time_tol`` / 2 (``binding``
    "time"). Where pass/fail changes without the time going through 28 s
    (reaching 35 deg decides: "reach"; or the time jumps from "never" to below 28 s where the rudder
    only just gets past the peak of the water's torque, as without damping: "threshold"), a plain
    bisection on pass/fail narrows the bracket to ``rel_tol`` and returns its passing end. The other
    arguments are those of :func:`imo_check`.
    """
    c = select_coefficients(coefficients)
    p = _imo_setup(u, n, hard_over_deg, target_deg, limit_s, tol_deg, dt)
    kw = dict(n_steps=int(round(duration / dt)), torque_model=torque_model)
    sides = _real(sides)
    limit = float(limit_s)
    lo, hi = float(Q_lo), float(Q_hi)
    for r in range(rounds):
        Qs = np.linspace(lo, hi, points + 1)[1:]
        ok = np.asarray(jnp.all(_imo_torques(ship, c, gear, _real(Qs), sides, p, **kw).passes, axis=1))
        if r == 0 and not ok[-1]:
            return MinTorque(float("nan"), (lo, hi), float("nan"), float("nan"), "none")
        first = int(np.argmax(ok))
        lo, hi = (float(Qs[first - 1]) if first > 0 else lo), float(Qs[first])

    at_lo = _imo_sides(ship, c, eqx.tree_at(lambda g: g.Q_max, gear, _real(lo)), sides, p, **kw)
    reach_binds = bool(jnp.all(at_lo.time_35_to_30 <= limit))
    t, g = _imo_time_and_grad(ship, c, gear, _real(hi), sides, p, **kw)
    Q, a, b = hi, lo, hi  # time(a) > limit (or the rudder never gets there), time(b) <= limit
    if not reach_binds:
        for _ in range(newton_steps):
            if abs(float(t) - limit) < time_tol:
                break
            newton = Q - (float(t) - limit) / float(g) if np.isfinite(float(g)) and float(g) < 0 else np.nan
            Q = newton if a < newton < b else 0.5 * (a + b)
            t, g = _imo_time_and_grad(ship, c, gear, _real(Q), sides, p, **kw)
            if np.isfinite(float(t)) and float(t) <= limit:
                b = Q
            else:
                a = Q
    binding = "reach" if reach_binds else "time"
    if not reach_binds and abs(float(t) - limit) < time_tol and np.isfinite(float(g)) and float(g) < 0:
        # land on the passing side of the root: time = limit - time_tol / 2 (a fraction of a N m more)
        Q = Q + (limit - 0.5 * time_tol - float(t)) / float(g)
        t, g = _imo_time_and_grad(ship, c, gear, _real(Q), sides, p, **kw)
    if reach_binds or not abs(float(t) - limit) < time_tol:
        # pass/fail changes without time(Q) going through 28 s (reaching 35 deg decides, or the time jumps
        # where the rudder only just gets past the torque peak): bisect on pass/fail to rel_tol
        binding = "reach" if reach_binds else "threshold"
        while b - a > rel_tol * b:
            mid = 0.5 * (a + b)
            g_mid = eqx.tree_at(lambda x: x.Q_max, gear, _real(mid))
            if bool(jnp.all(_imo_sides(ship, c, g_mid, sides, p, **kw).passes)):
                b = mid
            else:
                a = mid
        Q = b
        t, g = _imo_time_and_grad(ship, c, gear, _real(Q), sides, p, **kw)
    return MinTorque(float(Q), (a, b), float(t), float(g), binding)


# ------------------------------------------------------------------------------------ cases, files


def _to_deg(x):
    return np.rad2deg(np.asarray(x))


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


def _figure(nrows=1, ncols=1, size=(8.0, 4.5)):
    from matplotlib.figure import Figure  # no pyplot: no global backend state

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _json_float(x):
    x = float(x)
    return x if math.isfinite(x) else None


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
    cols = {"t_s": np.asarray(runs.t[0])}
    result = {"case": "zigzag", "ship": ship.name, "gear": gear, "u_m_s": u, "n_1_s": n, "runs": []}
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(cols["t_s"], _to_deg(runs.delta_order[0]), "k--", lw=1, label="ordered")
    for i, Q in enumerate(torques):
        run = jax.tree_util.tree_map(lambda x, i=i: x[i], runs)
        tag = f"Q{Q / 1e3:.0f}kNm_"
        cols.update(_run_columns(run, tag))
        result["runs"].append({"Q_max_kNm": Q / 1e3, **_zigzag_metrics(run, order, base)})
        ax.plot(cols["t_s"], _to_deg(run.delta), label=f"Q_SG,max = {Q / 1e3:.0f} kNm")
    ax.set(xlabel="t [s]", ylabel="rudder angle [deg]", title=f"{ship.name}: rudder order +-10 deg ({gear})")
    ax.grid(True, alpha=0.3)
    ax.legend()
    _write_csv(out / "timeseries.csv", cols)
    fig.savefig(out / "zigzag.png", dpi=110)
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
    fig, ax = _figure(1, 2, size=(11.0, 4.2))
    ax[0, 0].plot(run.t, _to_deg(run.delta), label="rudder angle")
    ax[0, 0].axvline(t_fail, color="r", lw=1, ls=":", label="oil pressure lost")
    if match is not None:
        ax[0, 0].axhline(match["delta_deg"], color="k", lw=1, ls="--", label="stable zero of F_Q")
    ax[0, 0].set(xlabel="t [s]", ylabel="delta [deg]", title=f"{ship.name}: free-running rudder (5.10)")
    dd = np.linspace(-60.0, 60.0, 1201)
    fq = np.asarray(evaluate(ship, c, u, 0.0, 0.0, n, jnp.deg2rad(dd)).F_Q) / 1e3
    ax[0, 1].plot(dd, fq)
    ax[0, 1].axhline(0.0, color="k", lw=0.8)
    for z in zeros:
        if abs(z["delta_deg"]) <= 60:
            ax[0, 1].plot(z["delta_deg"], 0.0, "o" if z["stable"] else "x", color="k")
    ax[0, 1].set(xlabel="delta [deg]", ylabel="F_Q [kNm]", title="F_Q(delta): o stable, x unstable zero")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    ax[0, 0].legend()
    fig.savefig(out / "oil_loss.png", dpi=110)
    return result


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
    fig, ax = _figure()
    ax = ax[0, 0]
    for name in gears:
        g = default_gear(name, ship=ship, max_rate=math.radians(max_rate_deg_s), Q_max=Q_max)
        res = imo_check(ship, c, g, **kw)
        mt = min_passing_torque(ship, c, g, rounds=rounds, points=points, **kw)
        result["gears"].append(
            {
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
        )
        (line,) = ax.plot(res.t[0], _to_deg(res.delta[0]), label=f"{name}, {Q_max / 1e3:.0f} kNm")
        if math.isfinite(mt.Q_min):
            at_min = imo_check(ship, c, eqx.tree_at(lambda x: x.Q_max, g, _real(mt.Q_min)), **kw)
            ax.plot(at_min.t[0], _to_deg(at_min.delta[0]), "--", color=line.get_color(), label=f"{name}, least passing")
    ax.axhline(-30.0, color="k", lw=0.8, ls=":")
    ax.axvline(28.0, color="k", lw=0.8, ls=":")
    ax.set(xlabel="t [s]", ylabel="delta [deg]", title=f"{ship.name}: IMO 35 -> 30 deg at {u:.2f} m/s, {n:.3f} 1/s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(out / "imo.png", dpi=110)
    return result


_SCENARIO_KEYS = {
    "gear": None,  # any SteeringGear field (checked by default_gear), plus the unit-suffixed forms
    "motion": {"t", "u", "n", "v", "r"},
    "order": {"t", "delta_deg", "zigzag_deg", "half_period", "n_orders", "t_first"},
    "failure": {"kind", "t_fail"},
    "run": {"dt", "duration", "delta0_deg"},
}


def _check_scenario(doc, path: Path):
    from .io import InputError

    unknown = set(doc) - set(_SCENARIO_KEYS)
    if unknown:
        raise InputError(f"{path}: unknown section(s) {sorted(unknown)}; sections are {sorted(_SCENARIO_KEYS)}")
    for section, keys in _SCENARIO_KEYS.items():
        sec = doc.get(section, {})
        if not isinstance(sec, dict):
            raise InputError(f"{path}: key {section!r} must be a table ([{section}])")
        if keys is not None and set(sec) - keys:
            raise InputError(f"{path}: unknown key(s) {sorted(f'{section}.{k}' for k in set(sec) - keys)}")
    if "motion" in doc and "t" in doc["motion"]:
        for k in ("u", "n"):
            if k not in doc["motion"]:
                raise InputError(f"{path}: missing key 'motion.{k}' (a motion history needs t, u and n)")
    order = doc.get("order", {})
    if order and "zigzag_deg" not in order and not {"t", "delta_deg"} <= set(order):
        raise InputError(f"{path}: [order] needs 'zigzag_deg' or both 't' and 'delta_deg'")


def _case_scenario(ship, c, out, path: Path):
    """A TOML scenario: [gear], [motion], [order], [failure], [run]; see docs/steering.md.

    Unknown sections or keys and malformed values are errors naming the file and the key.
    """
    from .io import InputError

    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    _check_scenario(doc, path)
    try:
        return _run_scenario(ship, c, out, path, doc)
    except (ValueError, TypeError, KeyError) as e:
        raise InputError(f"{path}: {type(e).__name__}: {e}") from None


def _run_scenario(ship, c, out, path: Path, doc):
    gd = dict(doc.get("gear", {}))
    gear_type = gd.pop("type", "piston")
    deg_keys = {"max_rate_deg_s": "max_rate", "delta_band_deg": "delta_band", "friction_rate_deg_s": "friction_rate"}
    overrides = {}
    for k, v in gd.items():
        if k == "Q_max_kNm":
            overrides["Q_max"] = 1e3 * float(v)
        elif k in deg_keys:
            overrides[deg_keys[k]] = math.radians(float(v))
        else:
            overrides[k] = float(v)
    g = default_gear(gear_type, ship=ship, **overrides)
    md = doc.get("motion", {})
    if "t" in md:
        motion = ShipMotion.history(md["t"], u=md["u"], n=md["n"], v=md.get("v", 0.0), r=md.get("r", 0.0))
    else:
        motion = ShipMotion.constant(
            u=md.get("u", float(ship.u_ref)), n=md.get("n", float(ship.n_ref)), v=md.get("v", 0.0), r=md.get("r", 0.0)
        )
    od = doc.get("order", {"t": [0.0], "delta_deg": [0.0]})
    if "zigzag_deg" in od:
        order = zigzag_order(
            od["zigzag_deg"], half_period=od.get("half_period", 25.0), n_orders=od.get("n_orders", 5),
            t_first=od.get("t_first", 1.0),
        )  # fmt: skip
    else:
        order = table_order(od["t"], od["delta_deg"])
    fd = doc.get("failure", {})
    fail = failure(fd.get("kind", "none"), fd.get("t_fail", 0.0))
    rd = doc.get("run", {})
    dt, duration = float(rd.get("dt", 0.01)), float(rd.get("duration", 60.0))
    delta0 = math.radians(float(rd.get("delta0_deg", float(_to_deg(order.delta[0])))))
    run = simulate(ship, c, g, motion, order, fail, delta0=delta0, dt=dt, n_steps=int(round(duration / dt)))
    _write_csv(out / "timeseries.csv", {"t_s": np.asarray(run.t), **_run_columns(run)})
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(run.t, _to_deg(run.delta), label="rudder angle")
    ax.plot(run.t, _to_deg(run.delta_order), "k--", lw=1, label="ordered")
    ax.set(xlabel="t [s]", ylabel="delta [deg]", title=f"{ship.name}: scenario {path.name}")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.savefig(out / "scenario.png", dpi=110)
    return {
        "case": "scenario",
        "scenario": str(path),
        "ship": ship.name,
        "gear": gear_type,
        "failure": fd.get("kind", "none"),
        "final_delta_deg": float(_to_deg(run.delta[-1])),
        "max_delta_deg": float(_to_deg(run.delta).max()),
        "min_delta_deg": float(_to_deg(run.delta).min()),
    }


def steer_case(case: str, ship_name: str, out_dir, **options) -> dict:
    """Run a steering case and write ``result.json``, ``timeseries.csv`` (not for "imo") and a PNG into ``out_dir``.

    Cases (sec. 5.3.3, at ukc 100 %):

    * ``"zigzag"``: Fig. 19a, rudder order +-10 deg alternating every 25 s at the approach condition
      (the ship's reference point), Q_SG,max = 1000 and 100 kNm (piston): ``zigzag.png``.
    * ``"oil-loss"``: Fig. 19b, the rudder held at -10 deg loses oil pressure at t = 5 s and runs free
      (5.10); ``result.json`` has ``final_delta_deg`` and ``torque_free_delta_deg`` (the stable zero
      of F_Q(delta) nearest the end angle) and every zero of F_Q: ``oil_loss.png``.
    * ``"imo"``: the 35 -> 30 deg check at full speed (:func:`full_speed_condition`) per gear type at
      Q_SG,max = 1000 kNm and the least passing torque (:func:`min_passing_torque`), with a gear of
      2.5 deg/s (``max_rate_deg_s``; at 65 deg in 28 s no torque passes, see
      ``time_ample_torque_default_rate_s``): ``imo.png``.
    * a path to a ``.toml`` scenario (or ``"scenario"`` with ``scenario=PATH``): see docs/steering.md.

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
    elif case == "zigzag":
        result = _case_zigzag(ship, c, out, **options)
    elif case == "oil-loss":
        result = _case_oil_loss(ship, c, out, **options)
    elif case == "imo":
        result = _case_imo(ship, c, out, **options)
    else:
        raise ValueError(f"unknown steering case {case!r} (zigzag, oil-loss, imo or a .toml scenario)")
    (out / "result.json").write_text(json.dumps(result, indent=2))
    return result
