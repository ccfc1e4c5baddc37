"""The steering gear (sec. 5.3): its parameters, its available torque and the torques on the rudder stock.

The gear cannot push with more than its available torque

    Q_avail(delta) = Q_SG,max cos^p(delta),  p = 1 piston (5.8), 0 rotary vane (5.9), 2 ram (5.4)

and the rudder moves no faster than the maximum rudder rate ("the rudder velocity is limited by the
maximally available rudder speed", sec. 5.3.2). The gear is modelled as what a positive-displacement
hydraulic drive is, a **rate servo with a torque limit and a hydraulic lock** (smooth, so that
``jax.grad`` goes through every run):

    rate_cmd = f_rate(t) max_rate tanh((delta_order - delta) / delta_band)     the pumps' rate
    Q_hold   = F_Q + Q_damp + Q_fric - I rate / tau                             the lock: rudder to rest in tau
    P        = I rate_cmd / tau                                                 drive to rate_cmd
    h+-      = relu(Q_avail(delta) -+ Q_hold)                                   headroom in each direction
    Q_SG     = f_torque(t) (Q_hold + drive(P; h+, h-))                          drive: P capped at h+ or -h-

The oil in the cylinders is locked: whatever the water's torque, the gear holds the rudder and never
lets it move faster than rate_cmd, nor against it (Q_hold is not limited). What the torque limit caps
is the push: the part of Q_SG that moves the rudder against the water, the headroom between Q_avail
and what holding already takes. So (5.7) gives d rate/dt = (drive tau / I - rate)/tau with drive
between 0 and P: the rate relaxes towards a value between 0 and rate_cmd, at rate_cmd where the gear
has torque to spare (a large order is executed at exactly max_rate), slower where it has not, and 0
(a stalled but locked gear, which does not creep) where the water's torque exceeds Q_avail. ``drive``
is the soft minimum P h / (|P|^8 + h^8)^(1/8) of P and the headroom h in its direction: exactly 0 at
P = 0 (a frozen gear holds exactly) and at h = 0, never beyond either; relu is exact below 0 and
rounded (C^1) over [0, w], w = torque_width Q_SG,max.
f_rate and f_torque are the failure factors (:class:`rudderjax.steering.Failure`); with the oil
pressure lost (f_torque = 0) there is no lock either: Q_SG = 0, the free-running rudder (5.10).

Water and bearings add, as documented parameters of :class:`SteeringGear`:

    Q_damp = (damping + pitch_damping 1/2 rho A_R c^2 V_R) rate      rotational damping in water
    Q_fric = friction_arm |F_R| tanh(rate / friction_rate)            bearing friction (smooth Coulomb)

The damping is not in the paper; ``damping_model="paper"`` switches all of it off ((5.7)/(5.10)
exactly, see :data:`DAMPING_MODELS`). The rudder stops at +-``stop`` are applied by the integrator
(:func:`rudderjax.steering.simulate`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

from .._numerics import as_real, safe_norm
from ..model import evaluate
from ..ship import Ship
from .inputs import Failure, RudderOrder, ShipMotion

__all__ = ["GEAR_TYPES", "DAMPING_MODELS", "SteeringGear", "default_gear", "GearTorques", "gear_torques"]

#: Exponent p of cos(delta) in the available torque, per gear type: (5.9), (5.8), (5.4).
GEAR_TYPES = {"rotary-vane": 0, "piston": 1, "ram": 2}

#: The damping settings: the pitch damping C_q of each ("thin-aerofoil": C_L,alpha / 8, the default;
#: "paper": none, and no linear damping or friction either: (5.7) and (5.10) exactly).
DAMPING_MODELS = {"thin-aerofoil": 0.3725, "paper": 0.0}

# The KCS example of sec. 5.3.3 (full scale, L_pp = 230 m, sea water).
_DEFAULT_MAX_RATE = math.radians(65.0 / 28.0)  # rad/s
_DEFAULT_FRICTION_RATE = math.radians(0.25)  # rad/s
_DEFAULT_DELTA_BAND = math.radians(1.0)  # rad
_HARD_OVER = math.radians(35.0)  # rad, the largest order (SOLAS)
_DEFAULT_STOP = _HARD_OVER + math.radians(2.0)  # rad, the mechanical stops 2 deg beyond hard over
KCS_L_PP = 230.0
"""L_pp [m] of the full-scale KCS whose gear the defaults are (sec. 5.3.3); :func:`default_gear` scales from it."""
KCS_RHO = 1025.0
"""Water density [kg/m^3] of the full-scale KCS gear (sea water)."""

# the fields that default_gear scales and that its overrides may replace
_SCALED_FIELDS = (
    "Q_max max_rate m_rudder r_stock added_inertia damping pitch_damping friction_arm friction_rate tau delta_band torque_width"
).split()
_FIELDS = (*_SCALED_FIELDS, "stop")


class SteeringGear(eqx.Module):
    """Steering gear and rudder-stock parameters (SI, radians). Every numeric field is a traced leaf.

    Defaults are the KCS example of sec. 5.3.3 at full scale; see ``docs/guides/steering.md`` for where
    each comes from.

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
            (``damping_model``: "thin-aerofoil" 0.3725 = C_L,alpha / 8, quasi-steady thin-aerofoil theory
            about a quarter-chord stock scaled by the lift slope 2.98 /rad of the aspect-ratio-1.8 rudder;
            "paper" 0).
        friction_arm: bearing friction torque per unit rudder force, mu r_bearing [m] (default 0).
        friction_rate: rate [rad/s] over which the Coulomb friction is smoothed (tanh) (0.25 deg/s).
        tau: time constant of the rate servo [s] (default 0.05 s).
        delta_band: proportional band of the angle error [rad] (default 1 deg).
        torque_width: width of the smooth torque saturation, as a fraction of Q_max [-] (0.01).
        stop: the rudder stops at +-stop [rad] (default 37 deg: hard over 35 deg plus 2 deg); the contact
            is inelastic (:func:`rudderjax.steering.simulate`).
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
    stop: jax.Array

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
        pitch_damping=None,
        friction_arm=0.0,
        friction_rate=_DEFAULT_FRICTION_RATE,
        tau=0.05,
        delta_band=_DEFAULT_DELTA_BAND,
        torque_width=0.01,
        stop=_DEFAULT_STOP,
        damping_model: str = "thin-aerofoil",
    ):
        if gear not in GEAR_TYPES:
            raise ValueError(f"gear must be one of {sorted(GEAR_TYPES)}, got {gear!r}")
        if damping_model not in DAMPING_MODELS:
            raise ValueError(f"damping_model must be one of {sorted(DAMPING_MODELS)}, got {damping_model!r}")
        if pitch_damping is None:
            pitch_damping = DAMPING_MODELS[damping_model]
        if damping_model == "paper":
            extra = {
                k: v
                for k, v in (("pitch_damping", pitch_damping), ("damping", damping), ("friction_arm", friction_arm))
                if not isinstance(v, jax.core.Tracer) and float(v) != 0.0
            }
            if extra:
                raise ValueError(f"damping_model 'paper' has no damping or friction; got {sorted(extra)} != 0")
        self.cos_power = as_real(GEAR_TYPES[gear])
        self.Q_max = as_real(Q_max)
        self.max_rate = as_real(max_rate)
        self.m_rudder = as_real(m_rudder)
        self.r_stock = as_real(r_stock)
        self.added_inertia = as_real(added_inertia)
        self.damping = as_real(damping)
        self.pitch_damping = as_real(pitch_damping)
        self.friction_arm = as_real(friction_arm)
        self.friction_rate = as_real(friction_rate)
        self.tau = as_real(tau)
        self.delta_band = as_real(delta_band)
        self.torque_width = as_real(torque_width)
        self.stop = as_real(stop)

    @property
    def inertia(self):
        """I_ZZ,rudder = m_rudder r_stock^2 (5.11) plus the added inertia [kg m^2]."""
        return self.m_rudder * self.r_stock**2 + self.added_inertia

    @property
    def gear(self) -> str:
        """The gear type's name (needs a concrete ``cos_power``)."""
        p = float(self.cos_power)
        return next(name for name, q in GEAR_TYPES.items() if q == p)

    @property
    def damping_model(self) -> str:
        """The damping setting: "paper" (no damping or friction), "thin-aerofoil" (its C_q alone) or "custom"."""
        c_q, c_0, mu = float(self.pitch_damping), float(self.damping), float(self.friction_arm)
        if c_q == c_0 == mu == 0.0:
            return "paper"
        return "thin-aerofoil" if c_q == DAMPING_MODELS["thin-aerofoil"] and c_0 == 0.0 else "custom"

    def available_torque(self, delta):
        """Q_SG,max cos^p(delta) [N m]: piston (5.8), rotary vane (5.9), ram (5.4).

        cos^p is written as the quadratic in cos(delta) through p = 0, 1, 2 (Lagrange weights in p), which
        is exact at those p, has no power of a negative number, and is smooth in every leaf. Beyond
        |delta| = 90 deg the cosine is taken as 0 (a tiller or ram drive has no lever left there).
        """
        p, c = self.cos_power, jnp.maximum(jnp.cos(delta), 0.0)
        w0, w1, w2 = 0.5 * (p - 1.0) * (p - 2.0), -p * (p - 2.0), 0.5 * p * (p - 1.0)
        return self.Q_max * (w0 + w1 * c + w2 * c * c)

    def fields(self) -> dict:
        """Every numeric field but the gear type, as floats (SI, radians): what :func:`default_gear` takes."""
        return {name: float(getattr(self, name)) for name in _FIELDS}


def default_gear(
    gear: str = "piston", *, ship: Ship | None = None, damping_model: str = "thin-aerofoil", **overrides
) -> SteeringGear:
    """The KCS gear of sec. 5.3.3, Froude-scaled to ``ship`` (default: full scale, L_pp = 230 m).

    With lambda = 230 m / L_pp and k = rho / 1025 kg/m^3: torques scale with k lambda^-4, inertia with
    k lambda^-5, lengths with 1/lambda, rates with sqrt(lambda), times with 1/sqrt(lambda); angles (the
    stops, the band) do not scale. ``damping_model`` is "thin-aerofoil" or "paper" (:data:`DAMPING_MODELS`).
    ``overrides`` (SI, at the ship's scale) replace fields after scaling, e.g. ``Q_max=1e5``. For a ship's
    own ``[steering]`` section use :func:`rudderjax.steering.ship_gear`.
    """
    unknown = set(overrides) - set(_FIELDS)
    if unknown:
        raise ValueError(f"unknown SteeringGear field(s) {sorted(unknown)}")
    base = SteeringGear(gear, damping_model=damping_model)
    fields = base.fields()
    if ship is not None:
        lam = KCS_L_PP / float(ship.L_pp)
        k = float(ship.rho) / KCS_RHO
        scale = {
            "Q_max": k * lam**-4,
            "max_rate": lam**0.5,
            "m_rudder": k * lam**-3,
            "r_stock": 1 / lam,
            "added_inertia": k * lam**-5,
            "damping": k * lam**-4.5,
            "friction_arm": 1 / lam,
            "friction_rate": lam**0.5,
            "tau": lam**-0.5,
        }
        fields = {name: v * scale.get(name, 1.0) for name, v in fields.items()}
    fields.update(overrides)
    return SteeringGear(gear, damping_model=damping_model, **fields)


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


_DRIVE_POWER = 8  # k of the soft minimum P h / (|P|^k + h^k)^(1/k)


def _relu(x, width):
    """max(x, 0) with its corner rounded over [0, width] (C^1): exactly 0 for x <= 0, x - width/2 beyond width."""
    return jnp.where(x <= 0.0, 0.0, jnp.where(x < width, 0.5 * x * x / width, x - 0.5 * width))


def _drive(P, head_up, head_down):
    """The drive torque [N m]: P capped at the headroom h (head_up for P >= 0, head_down for P < 0) by the soft
    minimum P h / (|P|^k + h^k)^(1/k): exactly 0 at P = 0 or h = 0, never beyond P or h, within (P/h)^k / k of P
    with ample headroom and within (h/P)^k / k of h when torque-bound (k = 8)."""
    h = jnp.where(P >= 0, head_up, head_down)
    a = jnp.abs(P)
    big, small = jnp.maximum(a, h), jnp.minimum(a, h)
    some = big > 0
    big_safe = jnp.where(some, big, 1.0)  # double where: finite value and gradient at P = h = 0
    norm = big_safe * (1.0 + (small / big_safe) ** _DRIVE_POWER) ** (1.0 / _DRIVE_POWER)  # (|P|^k + h^k)^(1/k)
    return jnp.where(some, P * h / norm, 0.0)


def gear_torques(
    ship: Ship,
    coefficients,
    gear: SteeringGear,
    motion: ShipMotion,
    order: RudderOrder,
    fail: Failure,
    t,
    delta,
    rate,
    *,
    torque_model: str = "5.3",
) -> GearTorques:
    """The right-hand side of (5.7) at time t [s], rudder angle delta [rad] and rate [rad/s].

    See the module docstring for the servo, the hydraulic lock, the torque limit (5.4), (5.8), (5.9), the
    failures and the damping and friction torques. ``coefficients`` is one :class:`rudderjax.Coefficients` set.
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
    Q_avail = gear.available_torque(delta)
    width = jnp.maximum(gear.torque_width * gear.Q_max, 1e-6)  # N m; keeps Q_max = 0 finite
    Q_hold = f.F_Q + Q_damp + Q_fric - I * rate / gear.tau  # the lock: holds against any torque
    drive = _drive(I * rate_cmd / gear.tau, _relu(Q_avail - Q_hold, width), _relu(Q_avail + Q_hold, width))
    Q_SG = torque_factor * (Q_hold + drive)
    accel = (Q_SG - f.F_Q - Q_damp - Q_fric) / I
    return GearTorques(accel, Q_SG, f.F_Q, Q_damp, Q_fric, Q_avail, delta_order, rate_cmd)
