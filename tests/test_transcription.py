"""The signed-square form of the inflow equals the printed equations (4.4)-(4.13) branch by branch, except
for the documented quadrant-1 departure where the jet reverses at the rudder (u_RP < 0)."""

import math

import numpy as np
import pytest
from reference import u_R_printed

from rudderjax.inflow import inflow_components, longitudinal_inflow


def _random_points(rng, quadrant, count):
    pts = []
    while len(pts) < count:
        u = rng.uniform(0.0, 2.5)
        n = rng.uniform(0.0, 20.0)
        if rng.random() < 0.15:  # near bollard pull and near n = 0, where branches switch
            u *= 1e-3 if rng.random() < 0.5 else 1.0
            n *= 1e-3 if u > 1e-2 else 1.0
        su, sn = {1: (1, 1), 2: (1, -1), 3: (-1, -1), 4: (-1, 1)}[quadrant]
        zeta = rng.uniform(0.6, 1.2)
        p = dict(
            u=su * u,
            n=sn * n,
            D_P=rng.uniform(0.1, 8.0),
            w_T=rng.uniform(0.0, 0.45),
            zeta=zeta,
            K_m=rng.uniform(0.2, 0.95) * min(zeta, 1.0),  # K_m < zeta: the Q1 jet never reverses (see below)
            eta=rng.uniform(0.2, 1.0),
            C_T=rng.uniform(-0.25, 0.6),
            uplift=rng.uniform(0.3, 2.5) if quadrant == 4 else 1.0,
        )
        if quadrant == 1:
            s = np.sin(np.arctan2((1 - p["w_T"]) * p["u"], 0.7 * np.pi * p["n"] * p["D_P"]))
            if s * s + p["C_T"] < 0:  # (4.4) has no real value there: not a point of the model
                continue
        pts.append(p)
    return pts


@pytest.mark.parametrize("quadrant", [1, 2, 3, 4])
def test_signed_square_form_equals_printed_equations(rng, quadrant):
    pts = _random_points(rng, quadrant, 400)
    keys = pts[0].keys()
    arrays = {k: np.array([p[k] for p in pts]) for k in keys}
    got = np.asarray(longitudinal_inflow(arrays.pop("u"), arrays.pop("n"), **arrays))
    want = np.array([u_R_printed(**p) for p in pts])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("quadrant", [2, 4])
def test_both_dominance_branches_are_exercised(rng, quadrant):
    """The random points reach both sides of (4.5)/(4.10) and both signs of u_RP, so each printed
    branch is compared, not only one."""
    pts = _random_points(rng, quadrant, 400)
    cond, sign_rp = [], []
    for p in pts:
        q = dict(p)
        u, n = q.pop("u"), q.pop("n")
        eta = q.pop("eta")
        u_R0, u_RP = inflow_components(u, n, **q)
        cond.append(eta * float(u_RP) ** 2 >= (1 - eta) * float(u_R0) ** 2)
        sign_rp.append(float(u_RP) > 0)
    assert 0 < sum(cond) < len(cond)
    assert 0 < sum(sign_rp) < len(sign_rp)


def _q1_reversal(p):
    """Whether the quadrant-1 jet reverses at the rudder: K_m > zeta and C_T < -sin^2 eps [1 - (1 - zeta/K_m)^2]."""
    s = math.sin(math.atan2((1 - p["w_T"]) * p["u"], 0.7 * math.pi * p["n"] * p["D_P"]))
    return p["K_m"] > p["zeta"] and p["C_T"] < -s * s * (1 - (1 - p["zeta"] / p["K_m"]) ** 2)


def _q1_signed(p):
    """(4.4) with the jet's sign kept: zeta V_P ssqrt(eta inner |inner| + (1 - eta) sin^2 eps), the departure."""
    eps = math.atan2((1 - p["w_T"]) * p["u"], 0.7 * math.pi * p["n"] * p["D_P"])
    s, V = math.sin(eps), math.hypot(0.7 * math.pi * p["n"] * p["D_P"], (1 - p["w_T"]) * p["u"])
    inner = (1 - p["K_m"] / p["zeta"]) * s + p["K_m"] / p["zeta"] * math.sqrt(s * s + p["C_T"])
    x = p["eta"] * inner * abs(inner) + (1 - p["eta"]) * s * s
    return p["zeta"] * V * math.copysign(math.sqrt(abs(x)), x)


def test_quadrant_1_departs_from_printed_4_4_only_where_the_jet_reverses(rng):
    """K_m > zeta and a windmilling C_T, on both sides of the reversal condition: equal to the printed (4.4)
    where it does not hold, equal to (4.4) with the jet's sign kept (and below the printed) where it does."""
    pts = []
    for _ in range(600):
        zeta = rng.uniform(0.4, 1.0)
        p = dict(u=rng.uniform(0.1, 2.5), n=rng.uniform(0.05, 5.0), D_P=rng.uniform(0.1, 8.0), w_T=rng.uniform(0.0, 0.45))
        p.update(zeta=zeta, K_m=zeta * rng.uniform(1.05, 2.0), eta=rng.uniform(0.2, 1.0))
        s = math.sin(math.atan2((1 - p["w_T"]) * p["u"], 0.7 * math.pi * p["n"] * p["D_P"]))
        p["C_T"] = -s * s * rng.uniform(0.6, 1.0)  # windmilling, the radicand sin^2 eps + C_T >= 0
        pts.append(p)
    reversed_ = np.array([_q1_reversal(p) for p in pts])
    assert 50 < reversed_.sum() < len(pts) - 50  # both sides of the condition
    got = np.array([float(longitudinal_inflow(**p)) for p in pts])
    printed = np.array([u_R_printed(**p) for p in pts])
    signed = np.array([_q1_signed(p) for p in pts])
    u_RP = np.array([float(inflow_components(**{k: v for k, v in p.items() if k != "eta"})[1]) for p in pts])
    np.testing.assert_array_equal(u_RP < 0, reversed_)  # the condition is exactly u_RP < 0
    np.testing.assert_allclose(got[~reversed_], printed[~reversed_], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(got[reversed_], signed[reversed_], rtol=1e-10, atol=1e-12)
    assert np.all(got[reversed_] < printed[reversed_])


def test_quadrant_1_departure_keeps_u_R_monotone_in_C_T():
    """The issue's example (zeta 0.6, K_m 0.9, eta 0.8, u = 1 m/s, n = 2 1/s; D_P = 0.15 m, w_T = 0): as C_T
    falls through the reversal point the printed (4.4) turns and grows again; the package's u_R keeps falling."""
    p = dict(u=1.0, n=2.0, D_P=0.15, w_T=0.0, zeta=0.6, K_m=0.9, eta=0.8)
    s2 = math.sin(math.atan2(1.0, 0.7 * math.pi * 2.0 * 0.15)) ** 2
    C_rev = -s2 * (1 - (1 - 0.6 / 0.9) ** 2)  # the reversal point, -0.70 here
    C_T = np.linspace(-s2 + 1e-9, 0.2, 2001)
    got = np.asarray(longitudinal_inflow(C_T=C_T, **p))
    printed = np.array([u_R_printed(C_T=float(c), **p) for c in C_T])
    assert np.all(np.diff(got) > 0)  # more thrust, more inflow: everywhere
    assert np.any(np.diff(printed) < 0)  # the printed form is not monotone
    above = C_T >= C_rev
    np.testing.assert_allclose(got[above], printed[above], rtol=1e-10)
    at = float(longitudinal_inflow(C_T=-0.69, **p))  # just beyond the reversal point: the forms differ
    assert at == pytest.approx(0.1903, abs=1e-4) and u_R_printed(C_T=-0.69, **p) == pytest.approx(0.3283, abs=1e-4)
