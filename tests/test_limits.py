"""The paper's limits: (4.14)-(4.16) and Appendix 1 (9.24), (9.25), (9.31), (9.48), (9.49)."""

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.inflow import longitudinal_inflow

P = dict(D_P=0.15, w_T=0.3, zeta=0.95, K_m=0.6, eta=0.8)


def u_R(u, n, C_T, uplift=1.0, **kw):
    return float(longitudinal_inflow(u, n, **{**P, **kw}, C_T=C_T, uplift=uplift))


def curve_C_T(u, n, w_T=P["w_T"]):
    """A thrust coefficient that vanishes only at eps = +-90 deg, as the paper assumes (9.11)."""
    eps = np.arctan2((1 - w_T) * u, 0.7 * np.pi * n * P["D_P"])
    return 0.3 * np.cos(eps) + 0.1 * np.cos(eps) ** 2


def one_minus_w_R(zeta=P["zeta"], w_T=P["w_T"]):
    return zeta * (1 - w_T)  # (4.19)


@pytest.mark.parametrize("u", [1.3, 0.2, -0.2, -1.3])
def test_no_propeller_action_4_14(u):
    """(4.14) u_R = (1 - w_R) u at n = 0 with C_T(+-90 deg) = 0 (Q1 and Q3 by the paper's bounds)."""
    assert u_R(u, 0.0, C_T=curve_C_T(u, 0.0)) == pytest.approx(one_minus_w_R() * u, rel=1e-14)


@pytest.mark.parametrize("eta", [0.8, 0.3])  # both branches of (9.22)/(9.23) and (9.45)/(9.47)
@pytest.mark.parametrize("u, sign", [(1.0, -1.0), (-1.0, 1.0), (0.3, 1.0), (-0.3, -1.0)])
def test_n_to_zero_in_every_quadrant_9_25_9_49(eta, u, sign):
    """(9.25) Q2, (9.49) Q4 and the odd quadrants: u_R -> (1 - w_R) u as n -> 0, with a C_T(eps) that
    is non-zero away from +-90 deg; the convergence is linear in n."""
    errors = []
    for n in (1e-3, 1e-5, 1e-7):
        errors.append(abs(u_R(u, sign * n, C_T=curve_C_T(u, sign * n), eta=eta) - one_minus_w_R() * u))
    assert errors[-1] < 1e-6 * abs(u)
    assert errors[1] < 0.05 * errors[0] and errors[2] < 0.05 * errors[1]


def test_limit_fails_when_C_T_does_not_vanish_at_90_deg():
    """The paper's assumption is needed: with C_T(90 deg) != 0 the n = 0 limit (4.14) is lost."""
    assert abs(u_R(1.0, 0.0, C_T=0.2) - one_minus_w_R()) > 1e-2


def test_third_quadrant_n_zero_9_31():
    """(9.31): u_R = -zeta |(1 - w_T) u| = (1 - w_R) u for u < 0, n = 0."""
    u = -0.7
    assert u_R(u, 0.0, C_T=curve_C_T(u, 0.0)) == pytest.approx(-P["zeta"] * abs((1 - P["w_T"]) * u), rel=1e-14)


@pytest.mark.parametrize("n", [2.0, 11.0])
def test_bollard_pull_ahead_4_15_9_48(n):
    """(4.15) Q1 and (9.48) Q4 (u -> 0-): u_R = 0.7 pi n D_P K_m sqrt(eta C_T); no wake factor enters."""
    C_T = 0.28
    want = 0.7 * np.pi * n * P["D_P"] * P["K_m"] * np.sqrt(P["eta"] * C_T)
    assert u_R(0.0, n, C_T) == pytest.approx(want, rel=1e-14)
    assert u_R(-1e-12, n, C_T) == pytest.approx(want, rel=1e-9)
    for zeta, w_T in [(0.7, 0.0), (1.1, 0.4)]:
        assert u_R(0.0, n, C_T, zeta=zeta, w_T=w_T) == pytest.approx(want, rel=1e-14)


@pytest.mark.parametrize("n", [-2.0, -11.0])
def test_bollard_pull_astern_4_16_9_24(n):
    """(4.16) and (9.24): u_R = 0.7 pi n D_P (1 - K_m) sqrt(eta |C_T|) for n < 0, in Q2 (u = 0) and Q3 (u -> 0-)."""
    C_T = -0.19
    want = 0.7 * np.pi * n * P["D_P"] * (1 - P["K_m"]) * np.sqrt(P["eta"] * abs(C_T))
    assert u_R(0.0, n, C_T) == pytest.approx(want, rel=1e-14)
    assert u_R(-1e-12, n, C_T) == pytest.approx(want, rel=1e-9)


def test_limits_through_the_full_model(kcs):
    """The same limits hold through rudder_forces with the built-in KCS (its C_T honours C_T(+-90) = 0)."""
    c = kcs.coefficients[1.0]
    D = float(kcs.propeller.D_P)
    # (4.14) at n = 0, ahead and astern: 1 - w_R = zeta (1 - w_T) at eps* = +-90 deg
    for u in (0.8, -0.8):
        e = np.deg2rad(90.0 * np.sign(u))
        f = rj.rudder_forces(kcs, u=u, v=0.0, r=0.0, n=0.0, delta=5.0)
        want = float(c.lateral.zeta(e)) * (1 - float(c.w_T(e))) * u
        assert float(f.u_R) == pytest.approx(want, rel=1e-12)
    # (4.15) bollard pull ahead, (4.16) astern
    for n in (6.0, -6.0):
        f = rj.rudder_forces(kcs, u=0.0, v=0.0, r=0.0, n=n, delta=5.0)
        C_T = float(kcs.propeller.C_T(np.pi if n < 0 else 0.0))
        K = float(c.lateral.K_m(np.deg2rad(5.0)))
        jet = K if n > 0 else 1 - K
        want = 0.7 * np.pi * n * D * jet * np.sqrt(float(c.lateral.eta) * abs(C_T))
        assert float(f.u_R) == pytest.approx(want, rel=1e-12)


def test_bollard_pull_lateral_force_4_17(kcs):
    """(4.17) F_Y = 1/2 rho A_R eta C_T C_L (0.7 pi n D_P)^2 K_m^2 at bollard pull, v = r = 0."""
    n, delta = 8.0, 12.0
    c = kcs.coefficients[1.0].lateral
    f = rj.rudder_forces(kcs, u=0.0, v=0.0, r=0.0, n=n, delta=delta)
    C_T = float(kcs.propeller.C_T(0.0))
    C_L = float(kcs.rudder.open_water.C_L(np.deg2rad(delta)))
    want = (
        0.5
        * float(kcs.rho)
        * float(kcs.rudder.A_R)
        * float(c.eta)
        * C_T
        * C_L
        * (0.7 * np.pi * n * float(kcs.propeller.D_P)) ** 2
        * float(c.K_m(0.2)) ** 2
    )
    assert float(f.F_Y) == pytest.approx(want, rel=1e-12)


def test_first_quadrant_equals_the_mmg_inflow_at_the_approach_point(kcs):
    """In the first quadrant the model is the MMG u_R (Yasukawa & Yoshimura 2015) with kappa = K_m/zeta:
    with the built-in KP505 curve and the MMG-derived defaults, both agree at the approach condition."""
    u, n = 0.638, 5.2011
    f = rj.rudder_forces(kcs, u=u, v=0.0, r=0.0, n=n, delta=0.0)
    u_P = 0.645 * u
    J = u_P / (n * float(kcs.propeller.D_P))
    J_tab = np.array([0.50, 0.55])
    K_T = np.interp(J, J_tab, [0.2895, 0.2647])  # KP505, NMRI (package data)
    eta = 0.150 / 0.188
    mmg = 0.956 * u_P * np.sqrt(eta * (1 + 0.633 * (np.sqrt(1 + 8 * K_T / (np.pi * J**2)) - 1)) ** 2 + 1 - eta)
    assert float(f.u_R) == pytest.approx(mmg, rel=5e-4)
