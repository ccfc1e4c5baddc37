"""Written terms (rudderjax.written_terms): a part of the model times a multiplier, added to one component
with an amplitude: zero at amplitude 0, linear in it, differentiable, the same in a loop, through vmap and
jit, and in a coefficient file."""

import json

import jax
import numpy as np
import pytest

import rudderjax as rj
from rudderjax.campaign import to_rudder_frame
from rudderjax.parameters import parameters
from rudderjax.written_terms import Term, candidate_terms, with_terms

TERMS = [Term("drag", "delta", "sign", "F_X"), Term("lift", "alpha", "cos2", "F_T"), Term("q_torque", "eps_star", "sin", "F_Q")]
D = np.deg2rad(np.array([-30.0, -5.0, 0.0, 12.0, 35.0]))


def _forces(ship, c, delta=D):
    f = rj.evaluate(ship, c, 0.8, 0.05, 0.01, 6.0, delta, torque_model="5.3")
    return np.stack([np.asarray(f.F_X), np.asarray(f.F_Y), np.asarray(f.F_Q)])


def test_a_term_at_amplitude_zero_is_the_model_and_the_force_is_linear_in_it(kcs):
    c = kcs.coefficients[1.0]
    np.testing.assert_array_equal(_forces(kcs, with_terms(c, TERMS)), _forces(kcs, c))
    F0 = _forces(kcs, c)
    F1 = _forces(kcs, with_terms(c, TERMS, [0.1, 0.2, 0.01])) - F0
    F2 = _forces(kcs, with_terms(c, TERMS, [0.2, 0.4, 0.02])) - F0
    np.testing.assert_allclose(F2, 2 * F1, rtol=1e-10, atol=1e-12)
    # each term on its own component: the F_X term moves F_X only, the F_Q term F_Q only, the F_T term
    # F_X and F_Y along the chord, leaving F_N as it is
    only_x = _forces(kcs, with_terms(c, TERMS[:1], [0.1])) - F0
    assert np.all(only_x[1:] == 0) and np.any(only_x[0] != 0)
    only_t = _forces(kcs, with_terms(c, TERMS[1:2], [0.2])) - F0
    T, N = to_rudder_frame(np.rad2deg(D), only_t[0], only_t[1])
    np.testing.assert_allclose(N, 0.0, atol=1e-12)
    assert np.all(only_t[2] == 0) and np.any(T != 0)
    assert len(candidate_terms("F_N")) == 156 and {t.component for t in candidate_terms("F_N")} == {"F_N"}


def test_gradient_of_an_amplitude_matches_finite_differences_and_vmap_jit_loop_agree(kcs):
    c = with_terms(kcs.coefficients[1.0], TERMS, [0.1, -0.2, 0.01])
    theta, index, rebuild = parameters(c)
    name = f"term.{TERMS[1].name}"
    i = index(name)[0]
    assert index.names[i] == "term.F_T += lift x cos 2alpha" and index.n == len(parameters(kcs.coefficients[1.0])[1]) + 3

    def f(t):
        return rj.evaluate(kcs, rebuild(t), 0.8, 0.05, 0.01, 6.0, D[3]).F_X

    g = jax.grad(f)(theta)[i]
    h = 1e-6
    fd = (f(theta.at[i].add(h)) - f(theta.at[i].add(-h))) / (2 * h)
    assert float(g) == pytest.approx(float(fd), rel=1e-7)
    loop = np.stack([_forces(kcs, c, np.array([d]))[:, 0] for d in D], axis=1)
    np.testing.assert_allclose(_forces(kcs, c), loop, rtol=1e-12, atol=1e-12)
    vm = jax.vmap(lambda d: rj.evaluate(kcs, c, 0.8, 0.05, 0.01, 6.0, d).F_Y)(D)
    np.testing.assert_allclose(np.asarray(vm), _forces(kcs, c)[1], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="cannot be mirrored"):
        rj.mirror_coefficients(c)


def test_written_terms_round_trip_through_a_coefficient_file_and_bad_ones_name_the_key(kcs, tmp_path):
    c = with_terms(kcs.coefficients[1.0], TERMS, [0.1, -0.2, 0.01])
    path = tmp_path / "c.json"
    rj.save_coefficients(path, rj.CoefficientsByUKC(ukc=(1.0,), sets=(c,)))
    back = rj.load_coefficients(path)[1.0]
    assert back.terms.specs == tuple(TERMS)
    np.testing.assert_array_equal(_forces(kcs, back), _forces(kcs, c))
    doc = json.loads(path.read_text())
    assert doc["ukc"]["1"]["terms"][0] == {"component": "F_X", "part": "drag", "angle": "delta", "kind": "sign", "amplitude": 0.1}
    doc["ukc"]["1"]["terms"][1]["part"] = "thrust"
    path.write_text(json.dumps(doc))
    with pytest.raises(rj.InputError, match=r"ukc\.1\.terms\[1\].*part must be one of"):
        rj.load_coefficients(path)
    with pytest.raises(ValueError, match="angle and kind"):
        Term("lift", "delta")
