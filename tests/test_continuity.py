"""u_R and the forces are continuous across every quadrant boundary and every sign change."""

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.forcemap import operating_points
from rudderjax.inflow import inflow_components
from rudderjax.kinematics import apparent_loading_angle, loading_angle

QUANTITIES = ("u_R", "F_X", "F_Y", "F_Q")


def state(ship, u, n, v=0.03, r=0.01, delta=7.0):
    f = rj.rudder_forces(ship, u=u, v=v, r=r, n=n, delta=delta)
    return np.array([float(f.u_R), float(f.F_X), float(f.F_Y), float(f.F_Q)])


def scale(ship):
    f = rj.rudder_forces(ship, u=0.6, v=0.0, r=0.0, n=5.0, delta=20.0)
    return np.array([0.6, abs(float(f.F_X)), abs(float(f.F_Y)), abs(float(f.F_Q))])


@pytest.mark.parametrize(
    "boundary, point, axis",
    [
        ("Q1|Q4 (u -> 0+-, n > 0)", (0.0, 6.0), 0),
        ("Q2|Q3 (u -> 0+-, n < 0)", (0.0, -6.0), 0),
        ("Q1|Q2 (n -> 0+-, u > 0)", (0.5, 0.0), 1),
        ("Q3|Q4 (n -> 0+-, u < 0)", (-0.5, 0.0), 1),
        ("u = n = 0", (0.0, 0.0), 0),
    ],
)
def test_quadrant_boundaries(kcs, boundary, point, axis):
    sc = scale(kcs)
    for h in (1e-7, 1e-10):
        lo, hi = list(point), list(point)
        lo[axis] -= h
        hi[axis] += h
        jump = np.abs(state(kcs, *hi) - state(kcs, *lo)) / sc
        assert np.all(jump < 1e-4), f"{boundary}: jump {dict(zip(QUANTITIES, jump))} at h = {h}"


def _u_RP(ship, u, n, delta=7.0):
    c = ship.coefficients[1.0].lateral
    w_T_tab = ship.coefficients[1.0].w_T
    D = ship.propeller.D_P
    es = apparent_loading_angle(u, n, D_P=D)
    w_T = w_T_tab(es)
    C_T = ship.propeller.C_T(loading_angle(u, n, D_P=D, w_T=w_T))
    _, u_RP = inflow_components(u, n, D_P=D, w_T=w_T, zeta=c.zeta(es), K_m=c.K_m(np.deg2rad(delta)), C_T=C_T, uplift=c.uplift(es))
    return float(u_RP)


def _bisect(g, a, b, iters=200):
    ga = g(a)
    assert ga * g(b) < 0, "no sign change in the bracket"
    for _ in range(iters):
        m = 0.5 * (a + b)
        if ga * g(m) <= 0:
            b = m
        else:
            a, ga = m, g(m)
    return 0.5 * (a + b)


@pytest.mark.parametrize("quadrant, u, n_range", [(2, 0.5, (-0.5, -40.0)), (4, -0.3, (0.5, 40.0))])
def test_sign_changes_of_u_RP_and_u_R(kcs, quadrant, u, n_range):
    """Quadrants 2 and 4: both u_RP and u_R change sign along n; the forces do not jump there."""
    sc = scale(kcs)
    roots = {
        "u_RP": _bisect(lambda n: _u_RP(kcs, u, n), *n_range),
        "u_R": _bisect(lambda n: float(rj.rudder_forces(kcs, u=u, v=0.03, r=0.01, n=n, delta=7.0).u_R), *n_range),
    }
    for which, n0 in roots.items():
        for h in (1e-8, 1e-12):
            jump = np.abs(state(kcs, u, n0 + h) - state(kcs, u, n0 - h)) / sc
            # u_R ~ sqrt(distance) at its own zero (vertical tangent): allow sqrt(h)
            tol = 1e-4 if which == "u_RP" else 50 * np.sqrt(h)
            assert np.all(jump < tol), f"Q{quadrant} {which} = 0 at n = {n0}: jump {jump}"


def test_no_jump_on_a_fine_four_quadrant_scan(kcs):
    """Around the whole constant-V_ref circle of eps* and across beta = +-180 deg, adjacent points of a
    fine scan differ by little: no quadrant seam, table wrap or branch switch leaves a step."""
    eps = np.deg2rad(np.linspace(-180.0, 180.0, 36001))
    u, n = operating_points(kcs, eps)
    for v in (0.0, 0.05):
        f = rj.rudder_forces(kcs, u=u, v=v, r=0.0, n=n, delta=9.0)
        for name in ("F_X", "F_Y", "F_Q"):
            x = np.asarray(getattr(f, name))
            steps = np.abs(np.diff(x)) / np.ptp(x)
            assert steps.max() < 2e-3, (name, v, np.rad2deg(eps[np.argmax(steps)]))
    # beta through +-180 deg: moving astern, sway through zero
    vs = np.linspace(-0.02, 0.02, 4001)
    f = rj.rudder_forces(kcs, u=-0.5, v=vs, r=0.0, n=3.0, delta=9.0)
    for name in ("F_X", "F_Y", "F_Q"):
        x = np.asarray(getattr(f, name))
        assert (np.abs(np.diff(x)) / np.ptp(x)).max() < 2e-3
