"""Flow angles at the rudder and the rudder forces F_X, F_Y, eqs. (2.3)-(2.8).

Sign derivation (docs/model.md, "Conventions"). The rudder moves through the water with (u_R, v_R) in ship
axes (x forward, y starboard); the water meets it with -(u_R, v_R). With beta_R = arctan(-v_R/u_R)
(2.5), (u_R, v_R) = V_R (cos beta_R, -sin beta_R). Drag acts along the relative water velocity,
(-cos beta_R, sin beta_R); lift is perpendicular to it, (sin beta_R, cos beta_R), so that a
positive C_L at beta_R = 0 (flow from ahead, alpha > 0: trailing edge to port) pushes the rudder
to starboard. Hence, in ship axes,

    F_X = 1/2 rho A_R V_R^2 [C_L sin beta_R - C_D cos beta_R]
    F_Y = 1/2 rho A_R V_R^2 [C_L cos beta_R + C_D sin beta_R]

The paper prints (2.7)-(2.8) with +C_D cos beta_R and -C_D sin beta_R: in the axes used here that
would make the drag push the rudder forward (F . (u_R, v_R) = +1/2 rho A_R V_R^3 C_D). The forms above
are the printed ones with C_D -> -C_D; lift does no work and the drag dissipates
(F . (u_R, v_R) = -1/2 rho A_R V_R^3 C_D), which ``tests/test_invariants.py`` checks. They are
evaluated with V_R^2 sin beta_R = -V_R v_R and V_R^2 cos beta_R = V_R u_R, so no angle is needed.
"""

from __future__ import annotations

from typing import NamedTuple

from ._numerics import safe_atan2, safe_norm

__all__ = ["FlowAtRudder", "flow_at_rudder", "rudder_force"]


class FlowAtRudder(NamedTuple):
    """Inflow to the rudder for one force direction.

    Attributes:
        u_R, v_R: longitudinal and lateral inflow velocity [m/s].
        V_R: total inflow speed [m/s], (2.6).
        beta_R: drift angle at the rudder [rad], (2.5).
        alpha: inflow angle [rad], (2.3), not wrapped (every table is periodic).
    """

    u_R: object
    v_R: object
    V_R: object
    beta_R: object
    alpha: object


def flow_at_rudder(u_R, v_R, *, delta, delta0) -> FlowAtRudder:
    """beta_R (2.5), V_R (2.6) and alpha = delta + delta0 + beta_R (2.3); angles in rad."""
    beta_R = safe_atan2(-v_R, u_R)
    return FlowAtRudder(u_R=u_R, v_R=v_R, V_R=safe_norm(u_R, v_R), beta_R=beta_R, alpha=delta + delta0 + beta_R)


def rudder_force(flow: FlowAtRudder, *, C_L, C_D, rho, A_R):
    """Rudder forces (F_X, F_Y) [N] in ship axes, eqs. (2.7)-(2.8) with the signs derived above.

    Args:
        flow: the inflow (only u_R, v_R, V_R are used).
        C_L, C_D: open-water lift and drag coefficients at this flow's alpha [-].
        rho: water density [kg/m^3]; A_R: rudder area [m^2].
    """
    q = 0.5 * rho * A_R * flow.V_R
    F_X = q * (-C_L * flow.v_R - C_D * flow.u_R)
    F_Y = q * (C_L * flow.u_R - C_D * flow.v_R)
    return F_X, F_Y
