"""The rudder model assembled: kinematics -> inflow -> forces and torque, for one rudder or a twin pair.

This is the single place where the modules meet; the consumers (force maps, calibration,
discovery, steering) call :func:`rudder_forces` or :func:`evaluate`.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

from .coefficients import Coefficients, CoefficientsByUKC, InflowCoefficients
from .forces import FlowAtRudder, flow_at_rudder, rudder_force
from .inflow import lateral_inflow, longitudinal_inflow
from .kinematics import apparent_loading_angle, drift_angle, loading_angle, yaw_angle
from .ship import Ship, mirror_ship
from .tables import evaluate_tables
from .torque import TORQUE_MODELS, rudder_torque

__all__ = ["RudderForces", "TwinForces", "evaluate", "rudder_forces", "twin_rudder_forces", "select_coefficients"]


class RudderForces(NamedTuple):
    """Forces, torque and the inflow that produced them.

    Attributes:
        F_X, F_Y: rudder force along x (forward) and y (starboard) [N].
        F_Q: torque about the stock [N m], positive when it acts to reduce delta.
        flow_x: inflow of the longitudinal-force coefficient set (gives F_X).
        flow_y: inflow of the lateral-force coefficient set (gives F_Y and F_Q).
        eps_star: apparent propeller loading angle [rad]; eps: loading angle [rad].
    """

    F_X: object
    F_Y: object
    F_Q: object
    flow_x: FlowAtRudder
    flow_y: FlowAtRudder
    eps_star: object
    eps: object

    # The intermediates of the lateral force, the ones that matter for F_Y and F_Q.
    @property
    def u_R(self):
        return self.flow_y.u_R

    @property
    def v_R(self):
        return self.flow_y.v_R

    @property
    def beta_R(self):
        return self.flow_y.beta_R

    @property
    def alpha(self):
        return self.flow_y.alpha


def select_coefficients(coefficients, ukc=None) -> Coefficients:
    """A :class:`Coefficients` from a set or a per-ukc collection (default ukc = 1.0)."""
    if isinstance(coefficients, CoefficientsByUKC):
        return coefficients[1.0 if ukc is None else ukc]
    if ukc is not None:
        raise ValueError("ukc given but the coefficients are a single set")
    return coefficients


def _inflow(c: InflowCoefficients, *, u, v, r, n, delta, ship, w_T, C_T, eps_star, beta, gamma):
    u_R = longitudinal_inflow(
        u,
        n,
        D_P=ship.propeller.D_P,
        w_T=w_T,
        zeta=c.zeta(eps_star, principal=True),
        K_m=c.K_m(delta),
        eta=c.eta,
        C_T=C_T,
        uplift=c.uplift(eps_star, principal=True),
    )
    v_R = lateral_inflow(v, r, L_pp=ship.L_pp, k_Hv=c.k_Hv(beta, principal=True), k_Hr=c.k_Hr(gamma, principal=True))
    return flow_at_rudder(u_R, v_R, delta=delta, delta0=c.delta0)


@functools.partial(jax.jit, static_argnames=("torque_model",))
def evaluate(ship: Ship, coefficients: Coefficients, u, v, r, n, delta, *, torque_model: str = "5.3") -> RudderForces:
    """The model at operating points (u [m/s], v [m/s], r [rad/s], n [1/s], delta [rad]), broadcasting.

    Pure and jitted; ``jax.vmap`` and ``jax.grad`` go through it. ``torque_model`` is static.
    """
    if torque_model not in TORQUE_MODELS:
        raise ValueError(f"torque_model must be one of {TORQUE_MODELS}, got {torque_model!r}")
    u, v, r, n, delta = jnp.broadcast_arrays(*(jnp.asarray(x, dtype=jnp.result_type(float)) for x in (u, v, r, n, delta)))
    D_P = ship.propeller.D_P
    beta = drift_angle(u, v)
    gamma = yaw_angle(u, r, L_pp=ship.L_pp)
    eps_star = apparent_loading_angle(u, n, D_P=D_P)
    w_T = coefficients.w_T(eps_star, principal=True)
    eps = loading_angle(u, n, D_P=D_P, w_T=w_T)
    C_T = ship.propeller.C_T.jet(eps, principal=True)
    common = dict(u=u, v=v, r=r, n=n, delta=delta, ship=ship, w_T=w_T, C_T=C_T, eps_star=eps_star, beta=beta, gamma=gamma)
    flow_x = _inflow(coefficients.longitudinal, **common)
    flow_y = _inflow(coefficients.lateral, **common)
    ow = ship.rudder.open_water
    rho, A_R = ship.rho, ship.rudder.A_R
    C_L_x, C_D_x = evaluate_tables((ow.C_L, ow.C_D), flow_x.alpha)
    C_L_y, C_D_y, c_P_y = evaluate_tables((ow.C_L, ow.C_D, ow.c_P), flow_y.alpha)
    F_X, _ = rudder_force(flow_x, C_L=C_L_x, C_D=C_D_x, rho=rho, A_R=A_R)
    _, F_Y = rudder_force(flow_y, C_L=C_L_y, C_D=C_D_y, rho=rho, A_R=A_R)
    t = coefficients.torque
    F_Q = rudder_torque(
        torque_model,
        F_Y=F_Y,
        c_P_ow=c_P_y,
        chord=ship.rudder.chord,
        rho=rho,
        A_R=A_R,
        u=u,
        v=v,
        r=r,
        n=n,
        L_pp=ship.L_pp,
        D_P=D_P,
        c_P_eps=t.c_P_eps(eps_star, principal=True),
        c_P_alpha=t.c_P_alpha(flow_y.alpha),
        F_Q_beta=t.F_Q_beta(beta, principal=True),
        F_Q_gamma=t.F_Q_gamma(gamma, principal=True),
        F_Q_eps=t.F_Q_eps(eps_star, principal=True),
    )
    return RudderForces(F_X=F_X, F_Y=F_Y, F_Q=F_Q, flow_x=flow_x, flow_y=flow_y, eps_star=eps_star, eps=eps)


def rudder_forces(ship: Ship, coefficients=None, *, u, v, r, n, delta, ukc=None, torque_model: str = "5.3") -> RudderForces:
    """Rudder forces F_X, F_Y, torque F_Q and the inflow, at any operating points, all four quadrants.

    Args:
        ship: from :func:`rudderjax.load_ship`.
        coefficients: a :class:`Coefficients` or :class:`CoefficientsByUKC` (default ``ship.coefficients``).
        u, v: surge and sway velocity [m/s] (v > 0 to starboard); r: yaw rate [rad/s] (> 0 bow to
            starboard); n: propeller rate [1/s]; delta: rudder angle [deg] (> 0 trailing edge to port).
            All broadcast.
        ukc: under-keel clearance (fraction of draft) selecting a set of a :class:`CoefficientsByUKC`.
        torque_model: "2.9", "5.3" (default) or "5.12".

    Returns:
        :class:`RudderForces` (angles inside it in rad).
    """
    c = select_coefficients(ship.coefficients if coefficients is None else coefficients, ukc)
    return evaluate(ship, c, u, v, r, n, jnp.deg2rad(jnp.asarray(delta, dtype=jnp.result_type(float))), torque_model=torque_model)


class TwinForces(NamedTuple):
    """Twin rudders: each rudder's :class:`RudderForces` and the summed forces [N]."""

    port: RudderForces
    starboard: RudderForces
    F_X: object
    F_Y: object


def twin_rudder_forces(
    ship: Ship,
    coefficients=None,
    *,
    u,
    v,
    r,
    n_port,
    n_starboard,
    delta_port,
    delta_starboard,
    ukc=None,
    torque_model: str = "5.3",
) -> TwinForces:
    """Twin rudders behind twin propellers, mirrored per Appendix 2.

    ``ship`` and ``coefficients`` describe the portside rudder; the starboard rudder uses the
    mirrored open water and coefficients (:func:`rudderjax.mirror_ship`), so that a symmetric
    manoeuvre (v -> -v, r -> -r, delta_PS <-> -delta_SS, n_PS <-> n_SS) gives mirrored forces.
    Angles in degrees, as :func:`rudder_forces`. F_Q is returned per rudder (each about its stock).
    """
    c_port = select_coefficients(ship.coefficients if coefficients is None else coefficients, ukc)
    starboard_ship = mirror_ship(eqx.tree_at(lambda s: s.coefficients, ship, CoefficientsByUKC(ukc=(1.0,), sets=(c_port,))))
    port = rudder_forces(ship, c_port, u=u, v=v, r=r, n=n_port, delta=delta_port, torque_model=torque_model)
    starboard = rudder_forces(starboard_ship, u=u, v=v, r=r, n=n_starboard, delta=delta_starboard, torque_model=torque_model)
    return TwinForces(port=port, starboard=starboard, F_X=port.F_X + starboard.F_X, F_Y=port.F_Y + starboard.F_Y)
