"""Inflow to the rudder: longitudinal u_R in all four (u, n) quadrants, lateral v_R.

Longitudinal inflow, eqs. (4.4)-(4.13), derived in Appendix 1 (9.1)-(9.49)
-------------------------------------------------------------------------
With u_P = (1 - w_T) u, V_P = sqrt((0.7 pi n D_P)^2 + u_P^2) and sin(eps) = u_P / V_P, every quadrant
of the paper is the same momentum-theory construction:

    u_R0 = zeta u_P = (1 - w_R) u                                   hull part, (9.3)-(9.5)
    u_RP = u_R0 + J (sqrt(u_P^2 + C V_P^2) - |u_P|)                 jet part, (9.1), (9.12), (9.26), (9.32)
    u_R  = ssqrt(eta u_RP|u_RP| + (1 - eta) u_R0|u_R0|)             weighted average, (9.2), (9.18), (9.28), (9.34)

where ssqrt(x) = sign(x) sqrt(|x|), and per quadrant

    =====  ==============  ==========================  =============================
    Q      (u, n)          jet factor J                C
    =====  ==============  ==========================  =============================
    1      u >= 0, n >= 0  +K_m                        C_T          (4.4)
    2      u >= 0, n < 0   -(1 - K_m)                  |C_T|        (4.5)-(4.8)
    3      u < 0,  n <= 0  -(1 - K_m)                  |C_T|        (4.9)
    4      u < 0,  n > 0   +K_m * uplift(eps*)         |C_T|        (4.10)-(4.13), sec. 4.4.3
    =====  ==============  ==========================  =============================

Dividing by V_P gives the printed forms: u_RP / V_P = zeta sin(eps) + J (sqrt(sin^2 eps + C) - |sin eps|),
e.g. (4.8) (zeta + 1 - K_m) sin eps - (1 - K_m) sqrt(sin^2 eps + |C_T|) in Q2. The signed-square
average reproduces both branches of each dominance condition (4.5)/(4.10): in Q2, when the propeller
dominates (eta u_RP^2 >= (1 - eta) u_R0^2) (4.6) is sign(u_RP) sqrt(eta u_RP^2 + sign(u_RP)(1-eta) u_R0^2),
which is ssqrt of the sum because u_R0 >= 0; otherwise (4.7) is sqrt(sign(u_RP) eta u_RP^2 + (1-eta) u_R0^2)
and the sum is positive. Q4 is the same with u_R0 <= 0 ((4.11), (4.12)). In Q3 both terms have one
sign (u_R0 <= 0 and u_RP <= u_R0).

In Q1 the signed square departs from the printed (4.4), which squares u_RP, where u_RP < 0: the jet
reverses at the rudder, which happens only when K_m > zeta and C_T < -sin^2(eps) [1 - (1 - zeta/K_m)^2]
(a strongly windmilling propeller; not with the MMG-derived defaults, K_m = kappa zeta < zeta).
There (4.4) counts the reversed jet as flow from ahead, so its u_R grows again as C_T falls further
(a harder-braking propeller giving a faster inflow); the signed square keeps the jet's direction, as
(4.6)/(4.7) and (4.11)/(4.12) do in Q2 and Q4, so u_R decreases monotonically with C_T. Both are
continuous, and equal wherever u_RP >= 0 (docs/model.md, "Quadrant 1 with u_RP < 0").
``tests/test_transcription.py`` checks the form against a branch-by-branch transcription of the
printed equations, and the Q1 departure on both sides of its condition.

Written without dividing by V_P, the expression is finite at u = n = 0 (u_R = 0), and the limits hold
by construction: (4.14)/(9.25)/(9.31)/(9.49) u_R = (1 - w_R) u at n = 0 when C_T(+-90 deg) = 0, and
(4.15)/(9.48), (4.16)/(9.24) at bollard pull.

Lateral inflow, eq. (4.22):  v_R = k_Hv(beta) v - k_Hr(gamma) r L_pp / 2.
"""

from __future__ import annotations

import jax.numpy as jnp

from ._numerics import safe_sqrt, signed_sqrt, signed_square
from .kinematics import quadrant_masks

__all__ = ["inflow_components", "longitudinal_inflow", "lateral_inflow"]


def inflow_components(u, n, *, D_P, w_T, zeta, K_m, C_T, uplift=1.0):
    """Hull and propeller parts (u_R0, u_RP) of the longitudinal inflow [m/s], eqs. (4.8), (4.13), (9.x).

    Args: as :func:`longitudinal_inflow`.

    Returns:
        (u_R0, u_RP): the inflow outside and inside the propeller jet.
    """
    q1, _, _, q4 = quadrant_masks(u, n)
    u_P = (1.0 - w_T) * u
    n_D = 0.7 * jnp.pi * n * D_P
    C = jnp.where(q1, C_T, jnp.abs(C_T))
    jet_factor = jnp.where(q1, K_m, jnp.where(q4, K_m * uplift, -(1.0 - K_m)))
    # sqrt(u_P^2 + C V_P^2) is the far-jet speed of momentum theory. It can only be imaginary in Q1
    # when a windmilling propeller has C_T < -sin^2(eps); the built-in curves never do (docs/data.md,
    # "Propeller curves"), and the clamp at 0 is where momentum theory gives no jet at all.
    jet_speed = safe_sqrt(u_P * u_P + C * (u_P * u_P + n_D * n_D))
    u_R0 = zeta * u_P
    u_RP = u_R0 + jet_factor * (jet_speed - jnp.abs(u_P))
    return u_R0, u_RP


def longitudinal_inflow(u, n, *, D_P, w_T, zeta, K_m, eta, C_T, uplift=1.0):
    """Longitudinal inflow velocity to the rudder u_R [m/s] in all four quadrants, eqs. (4.4)-(4.13).

    All arguments broadcast against each other. In Q1 this is (4.4) wherever the jet does not reverse at
    the rudder (u_RP >= 0); where it does (K_m > zeta, C_T < -sin^2(eps) [1 - (1 - zeta/K_m)^2]) the jet
    keeps its sign instead of being squared (a departure from the printed (4.4), module docstring).

    Args:
        u: surge velocity of the ship [m/s].
        n: propeller rate [1/s].
        D_P: propeller diameter [m].
        w_T: wake factor for the thrust at this point [-], w_T < 1.
        zeta: wake ratio (1 - w_R)/(1 - w_T) at this point [-], eq. (4.19).
        K_m: jet contraction at this point's rudder angle [-].
        eta: share of the rudder in the propeller jet [-], 0 < eta <= 1.
        C_T: jet thrust coefficient at this point's loading angle eps [-] (signed; (4.4) uses it
            as is, the other quadrants use |C_T|).
        uplift: quadrant-4 vortex-ring multiplier on K_m (ignored in quadrants 1-3).

    Returns:
        u_R [m/s], positive when the flow meets the rudder from ahead (as for u > 0).
    """
    u_R0, u_RP = inflow_components(u, n, D_P=D_P, w_T=w_T, zeta=zeta, K_m=K_m, C_T=C_T, uplift=uplift)
    return signed_sqrt(eta * signed_square(u_RP) + (1.0 - eta) * signed_square(u_R0))


def lateral_inflow(v, r, *, L_pp, k_Hv, k_Hr):
    """Lateral inflow velocity to the rudder v_R = k_Hv v - k_Hr r L_pp/2 [m/s], eq. (4.22).

    Args:
        v: sway velocity [m/s] (> 0 to starboard); r: yaw rate [rad/s] (> 0 bow to starboard);
        L_pp: length between perpendiculars [m]; k_Hv, k_Hr: flow straightening at this beta, gamma.
    """
    return k_Hv * v - k_Hr * r * (0.5 * L_pp)
