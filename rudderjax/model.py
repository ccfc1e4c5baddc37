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

from ._numerics import signed_sqrt, signed_square
from .coefficients import Coefficients, CoefficientsByUKC, InflowCoefficients
from .forces import FlowAtRudder, flow_at_rudder, rudder_force
from .inflow import inflow_components, lateral_inflow
from .kinematics import apparent_loading_angle, drift_angle, loading_angle, yaw_angle
from .openwater import with_suction_loss
from .ship import Ship, mirror_ship
from .tables import evaluate_tables
from .torque import TORQUE_MODELS, rudder_torque
from .written_terms import term_angles, term_forces, term_parts

__all__ = [
    "RudderForces",
    "TwinForces",
    "evaluate",
    "evaluate_staged",
    "evaluate_grid",
    "rudder_forces",
    "twin_rudder_forces",
    "select_coefficients",
]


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
    """A :class:`Coefficients` from a set or a per-ukc collection (default ukc = 1.0).

    Any ukc > 0 is accepted for a collection (:meth:`CoefficientsByUKC.at`): its own set, an
    interpolation between the two sets around it, or the nearest set outside their range.
    """
    if isinstance(coefficients, CoefficientsByUKC):
        return coefficients.at(1.0 if ukc is None else ukc)
    if ukc is not None:
        raise ValueError("ukc given but the coefficients are a single set")
    return coefficients


class _Point(NamedTuple):
    """The operating points and their kinematics (stage 1 of the model)."""

    u: object
    v: object
    r: object
    n: object
    delta: object
    beta: object
    gamma: object
    eps_star: object
    w_T: object
    eps: object


def _pair(table_x, table_y, x, *, principal=False):
    """A longitudinal-set and a lateral-set table at the same angles, one lookup when their knots agree."""
    if table_x.knots == table_y.knots:
        return evaluate_tables((table_x, table_y), x, principal=principal)
    return table_x(x, principal=principal), table_y(x, principal=principal)


def _stage_kinematics(L_pp, D_P, w_T_table, u, v, r, n, delta) -> _Point:
    """beta (2.1), gamma (2.2), eps* (4.3), w_T(eps*) and eps (4.2) of broadcast operating points."""
    u, v, r, n, delta = jnp.broadcast_arrays(*(jnp.asarray(x, dtype=jnp.result_type(float)) for x in (u, v, r, n, delta)))
    beta = drift_angle(u, v)
    gamma = yaw_angle(u, r, L_pp=L_pp)
    eps_star = apparent_loading_angle(u, n, D_P=D_P)
    w_T = w_T_table(eps_star, principal=True)
    eps = loading_angle(u, n, D_P=D_P, w_T=w_T)
    return _Point(u=u, v=v, r=r, n=n, delta=delta, beta=beta, gamma=gamma, eps_star=eps_star, w_T=w_T, eps=eps)


def _stage_thrust(C_T_table, eps):
    """The jet thrust coefficient C_T(eps) of the propeller's four-quadrant curve."""
    return C_T_table(eps, principal=True)


def _inflow_velocities(L_pp, D_P, cx: InflowCoefficients, cy: InflowCoefficients, p: _Point, C_T):
    """The inflow velocities ((u_R, v_R) of the longitudinal set, (u_R, v_R) of the lateral set):
    u_R (4.4)-(4.13), v_R (4.22); and the longitudinal set's jet pressure q_jet of the swirl term
    (:func:`_swirl_force`)."""
    zeta = _pair(cx.zeta, cy.zeta, p.eps_star, principal=True)
    uplift = _pair(cx.uplift, cy.uplift, p.eps_star, principal=True)
    K_m = _pair(cx.K_m, cy.K_m, p.delta)
    k_Hv = _pair(cx.k_Hv, cy.k_Hv, p.beta, principal=True)
    k_Hr = _pair(cx.k_Hr, cy.k_Hr, p.gamma, principal=True)
    out = []
    for j, c in enumerate((cx, cy)):
        u_R0, u_RP = inflow_components(p.u, p.n, D_P=D_P, w_T=p.w_T, zeta=zeta[j], K_m=K_m[j], C_T=C_T, uplift=uplift[j])
        u_R = signed_sqrt(c.eta * signed_square(u_RP) + (1.0 - c.eta) * signed_square(u_R0))  # (4.4), longitudinal_inflow
        out.append((u_R, lateral_inflow(p.v, p.r, L_pp=L_pp, k_Hv=k_Hv[j], k_Hr=k_Hr[j])))
        if j == 0:
            q_jet = _jet_pressure(p.n, c.eta, u_R0, u_RP)
    return out[0], out[1], q_jet


def _jet_pressure(n, eta, u_R0, u_RP):
    """q_jet = eta max(u_RP|u_RP| - u_R0|u_R0|, 0) for n > 0, else 0 [m^2/s^2]: the share of the rudder's
    inflow dynamic pressure that the propeller's slipstream adds (the rudder behind a propeller
    working ahead: quadrants 1 and 4), the measure of the slipstream's swirl in :func:`_swirl_force`."""
    return jnp.where(n > 0, eta * jnp.maximum(signed_square(u_RP) - signed_square(u_R0), 0.0), 0.0)


def _swirl_force(swirl, rho, A_R, q_jet):
    """The forward force of the slipstream's swirl on the rudder [N], added to F_X (the jet-swirl effect).

    The slipstream rotates: the part of the rudder in it meets the flow at a swirl angle phi, of
    opposite sign above and below the propeller axis. The lift on each part, 1/2 rho (eta A_R / 2)
    u_RP^2 C_L,alpha phi (perpendicular to the local flow), has the forward component lift x phi of the
    same sign on both: in all 1/2 rho eta A_R u_RP^2 C_L,alpha phi^2, with no net lateral force. With
    phi^2 = kappa_s^2 (1 - u_R0^2 / u_RP^2) (the swirl grows with the slipstream's acceleration, from
    momentum theory with rotation: the swirl angle is the tangential over the axial induced velocity,
    in a fixed ratio for a given propeller), this is

        F_X,swirl = swirl x 1/2 rho A_R q_jet,   q_jet = eta (u_RP^2 - u_R0^2)   (n > 0),   swirl = C_L,alpha kappa_s^2

    linear in the coefficient ``swirl`` (>= 0 physically; null 0: the model without it, exactly). It grows
    with the propeller loading and vanishes without the propeller (u_RP = u_R0), as the forward rudder
    force measured at delta = 0 behind a working propeller does (e.g. the HMRI KVLCC2 runs).
    """
    return swirl * (0.5 * rho * A_R) * q_jet


def _flows(cx: InflowCoefficients, cy: InflowCoefficients, p: _Point, velocities):
    """beta_R, V_R and alpha (2.3)-(2.6) of both sets from their inflow velocities."""
    return tuple(flow_at_rudder(u_R, v_R, delta=p.delta, delta0=c.delta0) for (u_R, v_R), c in zip(velocities[:2], (cx, cy)))


def _stage_inflow(L_pp, D_P, cx: InflowCoefficients, cy: InflowCoefficients, p: _Point, C_T):
    """The inflow (u_R (4.4)-(4.13), v_R (4.22), beta_R, V_R, alpha) of both coefficient sets, and q_jet."""
    velocities = _inflow_velocities(L_pp, D_P, cx, cy, p, C_T)
    return (*_flows(cx, cy, p, velocities), velocities[2])


def _stage_open_water(ow, alpha_x, alpha_y):
    """Open-water C_L, C_D at the longitudinal set's alpha; C_L, C_D, c_P at the lateral set's."""
    return (*evaluate_tables((ow.C_L, ow.C_D), alpha_x), *evaluate_tables((ow.C_L, ow.C_D, ow.c_P), alpha_y))


def _stage_forces(hull, rudder, t, torque_model, p: _Point, flow_x, flow_y, ow_values):
    """F_X from the longitudinal set, F_Y from the lateral set (2.7)-(2.8), and the torque F_Q.

    ``hull`` is (rho, L_pp, D_P) of the ship: the stage gets only the leaves it reads, so that a
    call of the compiled stage flattens a few arrays, not the whole ship with its coefficient sets.
    """
    C_L_x, C_D_x, C_L_y, C_D_y, c_P_y = ow_values
    rho, L_pp, D_P = hull
    A_R = rudder.A_R
    F_X, _ = rudder_force(flow_x, C_L=C_L_x, C_D=C_D_x, rho=rho, A_R=A_R)
    _, F_Y = rudder_force(flow_y, C_L=C_L_y, C_D=C_D_y, rho=rho, A_R=A_R)
    F_Q = rudder_torque(
        torque_model,
        F_Y=F_Y,
        c_P_ow=c_P_y,
        chord=rudder.chord,
        rho=rho,
        A_R=A_R,
        u=p.u,
        v=p.v,
        r=p.r,
        n=p.n,
        L_pp=L_pp,
        D_P=D_P,
        c_P_eps=t.c_P_eps(p.eps_star, principal=True),
        c_P_alpha=t.c_P_alpha(flow_y.alpha),
        F_Q_beta=t.F_Q_beta(p.beta, principal=True),
        F_Q_gamma=t.F_Q_gamma(p.gamma, principal=True),
        F_Q_eps=t.F_Q_eps(p.eps_star, principal=True),
    )
    return F_X, F_Y, F_Q


def _identity(f):
    return f


def _thrust_and_inflow(L_pp, D_P, C_T_table, cx, cy, p: _Point):
    return _stage_inflow(L_pp, D_P, cx, cy, p, _stage_thrust(C_T_table, p.eps))


def _open_water_and_forces(hull, rudder, t, torque_model, p: _Point, flow_x, flow_y, beyond, q_jet):
    """Open water, forces and torque; ``beyond`` is (swirl, suction_loss, terms): the two scalars beyond the
    paper and the written terms (:mod:`rudderjax.written_terms`; None: none)."""
    swirl, suction, terms = beyond
    C_L_x, C_D_x, C_L_y, C_D_y, c_P_y = _stage_open_water(rudder.open_water, flow_x.alpha, flow_y.alpha)
    ow_values = (
        *with_suction_loss(C_L_x, C_D_x, flow_x.alpha, suction),
        *with_suction_loss(C_L_y, C_D_y, flow_y.alpha, suction),
        c_P_y,
    )
    F_X, F_Y, F_Q = _stage_forces(hull, rudder, t, torque_model, p, flow_x, flow_y, ow_values)
    F_X = F_X + _swirl_force(swirl, hull[0], rudder.A_R, q_jet)
    if terms is None:
        return F_X, F_Y, F_Q
    rho, A_R = hull[0], rudder.A_R
    parts = term_parts(flow_y, ow_values[2], ow_values[3], q_jet, delta=p.delta, rho=rho, A_R=A_R, chord=rudder.chord)
    dX, dY, dQ = term_forces(terms, parts, term_angles(flow_y.alpha, p))
    return F_X + dX, F_Y + dY, F_Q + dQ


def _model(ship: Ship, c: Coefficients, u, v, r, n, delta, torque_model, stage=_identity) -> RudderForces:
    """The model as a chain of stages: kinematics -> thrust and inflow -> open water, forces and torque.

    ``stage`` wraps each stage function: the identity inside :func:`evaluate` (one program, which XLA
    fuses as it likes), a separately compiled executable in :func:`evaluate_staged`.
    """
    if torque_model not in TORQUE_MODELS:
        raise ValueError(f"torque_model must be one of {TORQUE_MODELS}, got {torque_model!r}")
    L_pp, D_P = ship.L_pp, ship.propeller.D_P
    p = stage(_stage_kinematics)(L_pp, D_P, c.w_T, u, v, r, n, delta)
    flow_x, flow_y, q_jet = stage(_thrust_and_inflow)(L_pp, D_P, ship.propeller.C_T.jet, c.longitudinal, c.lateral, p)
    hull = (ship.rho, L_pp, D_P)
    F_X, F_Y, F_Q = stage(_open_water_and_forces)(
        hull, ship.rudder, c.torque, torque_model, p, flow_x, flow_y, (c.swirl, c.suction_loss, c.terms), q_jet
    )
    return RudderForces(F_X=F_X, F_Y=F_Y, F_Q=F_Q, flow_x=flow_x, flow_y=flow_y, eps_star=p.eps_star, eps=p.eps)


def model_inflow(ship: Ship, c: Coefficients, u, v, r, n, delta):
    """The model up to the inflow velocities: the operating points with their kinematics, and
    ((u_R, v_R) longitudinal, (u_R, v_R) lateral, q_jet longitudinal). With :func:`model_forces`, :func:`evaluate`
    cut in two (tested: the same numbers); the calibration differentiates the parts apart."""
    L_pp, D_P = ship.L_pp, ship.propeller.D_P
    p = _stage_kinematics(L_pp, D_P, c.w_T, u, v, r, n, delta)
    return p, _inflow_velocities(L_pp, D_P, c.longitudinal, c.lateral, p, _stage_thrust(ship.propeller.C_T.jet, p.eps))


def model_forces(ship: Ship, c: Coefficients, p: _Point, velocities, torque_model) -> RudderForces:
    """The model from the inflow velocities on (see :func:`model_inflow`): it reads the
    coefficients only through delta0 and the torque tables."""
    flow_x, flow_y = _flows(c.longitudinal, c.lateral, p, velocities)
    hull = (ship.rho, ship.L_pp, ship.propeller.D_P)
    F_X, F_Y, F_Q = _open_water_and_forces(
        hull, ship.rudder, c.torque, torque_model, p, flow_x, flow_y, (c.swirl, c.suction_loss, c.terms), velocities[2]
    )
    return RudderForces(F_X=F_X, F_Y=F_Y, F_Q=F_Q, flow_x=flow_x, flow_y=flow_y, eps_star=p.eps_star, eps=p.eps)


@functools.partial(jax.jit, static_argnames=("torque_model",))
def evaluate(ship: Ship, coefficients: Coefficients, u, v, r, n, delta, *, torque_model: str = "5.3") -> RudderForces:
    """The model at operating points (u [m/s], v [m/s], r [rad/s], n [1/s], delta [rad]), broadcasting.

    Pure and jitted; ``jax.vmap`` and ``jax.grad`` go through it. ``torque_model`` is static.
    """
    return _model(ship, coefficients, u, v, r, n, delta, torque_model)


# the stages of evaluate_staged; a table gather opens each one, so that the gather (a scalar loop
# in XLA) reads stored angles instead of recomputing the chain that produced them
_STAGES = {
    _stage_kinematics: jax.jit(_stage_kinematics),
    _thrust_and_inflow: jax.jit(_thrust_and_inflow),
    _open_water_and_forces: jax.jit(_open_water_and_forces, static_argnums=(3,)),  # torque_model
}


def evaluate_staged(ship: Ship, coefficients: Coefficients, u, v, r, n, delta, *, torque_model: str = "5.3") -> RudderForces:
    """:func:`evaluate` as three separately compiled stages, for large forward evaluations (force maps).

    The numbers are those of :func:`evaluate` (tested: equal to round-off). Each stage is its own XLA
    program, so what one stage computes is stored once and read by the next. Given the whole model
    as one program, XLA's CPU backend copies shared intermediates into several loops, among them
    the scalar (not vectorised) loops of the table gathers, and runs 1.3-2x slower here
    (``benchmarks/bench_forcemap.py`` times both). Call it on concrete arrays; under ``jit``,
    ``grad`` or ``vmap`` use :func:`evaluate`.
    """
    return _model(ship, coefficients, u, v, r, n, delta, torque_model, stage=_STAGES.__getitem__)


@jax.jit
def _kinematics_once(L_pp, D_P, w_T_table, u, v, r, n, delta) -> _Point:
    """Stage 1 of :func:`evaluate_grid`: the kinematics of M operating points, once, as (1, M),
    with the D rudder angles as (D, 1); the later stages broadcast the two."""
    p = _stage_kinematics(L_pp, D_P, w_T_table, u, v, r, n, jnp.zeros_like(u))
    return p._replace(**{k: getattr(p, k)[None, :] for k in p._fields if k != "delta"}, delta=delta[:, None])


def evaluate_grid(ship: Ship, coefficients: Coefficients, u, v, r, n, delta, *, torque_model: str = "5.3") -> RudderForces:
    """The model on every (rudder angle, operating point) pair: the force-map engine.

    Args:
        u, v, r, n: operating points, 1-D arrays of one length M [m/s, m/s, rad/s, 1/s].
        delta: rudder angles, 1-D, length D [rad].

    Returns:
        :class:`RudderForces` whose arrays broadcast to (D, M): those that do not depend on delta
        (eps*, eps, v_R) come back (1, M).

    The stages of :func:`evaluate_staged`, with the first one (beta, gamma, eps*, w_T, eps: nothing
    there depends on delta) run once per operating point instead of once per pair; the others
    broadcast (1, M) against (D, 1). Every number is that of :func:`evaluate` at the same pair (tested).
    """
    u, v, r, n, delta = (jnp.asarray(x, dtype=jnp.result_type(float)) for x in (u, v, r, n, delta))
    if delta.ndim != 1 or u.ndim != 1:
        raise ValueError(f"evaluate_grid needs 1-D u and delta, got shapes {u.shape} and {delta.shape}")

    def kinematics_once(L_pp, D_P, w_T, u, v, r, n, _):
        return _kinematics_once(L_pp, D_P, w_T, u, v, r, n, delta)

    def stage(f):
        return kinematics_once if f is _stage_kinematics else _STAGES[f]

    return _model(ship, coefficients, u, v, r, n, None, torque_model, stage=stage)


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
