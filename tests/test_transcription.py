"""The signed-square form of the inflow equals the printed equations (4.4)-(4.13) branch by branch."""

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
            K_m=rng.uniform(0.2, 0.95) * min(zeta, 1.0),  # K_m < zeta: the Q1 jet never reverses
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
