"""The steering gear (sec. 5.3): its parameters, its available torque and the torques on the rudder stock.

The gear cannot give more than its available torque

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
``torque_width * Q_max * exp(-distance / width)``. f_rate and f_torque are the failure factors
(:class:`rudderjax.steering.Failure`).

Water and bearings add, as documented parameters of :class:`SteeringGear`:

    Q_damp = (damping + pitch_damping 1/2 rho A_R c^2 V_R) rate      rotational damping in water
    Q_fric = friction_arm |F_R| tanh(rate / friction_rate)            bearing friction (smooth Coulomb)
"""

from __future__ import annotations

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

from .._misc import safe_norm
from ..model import evaluate
from ..ship import Ship
from .inputs import Failure, RudderOrder, ShipMotion, _real

__all__ = ["GEAR_TYPES", "SteeringGear", "default_gear", "GearTorques", "gear_torques"]

#: Exponent p of cos(delta) in the available torque, per gear type: (5.9), (5.8), (5.4).
GEAR_TYPES = {"rotary-vane": 0, "piston": 1, "ram": 2}

# The KCS example of sec. 5.3.3 (full scale, L_pp = 230 m, sea water).
_DEFAULT_MAX_RATE = math.radians(65.0 / 28.0)  # rad/s
_DEFAULT_FRICTION_RATE = math.radians(0.25)  # rad/s
_DEFAULT_DELTA_BAND = math.radians(1.0)  # rad
_KCS_L_PP = 230.0
_KCS_RHO = 1025.0

# the fields that default_gear scales and that its overrides may replace
_SCALED_FIELDS = (
    "Q_max max_rate m_rudder r_stock added_inertia damping pitch_damping friction_arm friction_rate tau delta_band torque_width"
).split()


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
    fields = {name: getattr(base, name) for name in _SCALED_FIELDS}
    unknown = set(overrides) - set(fields)
    if unknown:
        raise ValueError(f"unknown SteeringGear field(s) {sorted(unknown)}")
    fields.update(overrides)
    return SteeringGear(gear, **fields)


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
