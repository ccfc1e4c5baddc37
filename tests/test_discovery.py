"""Discrepancy workflow (issue 5, first part): the effect library and the score-test loop on hidden effects."""

import equinox as eqx
import numpy as np
import pytest

import rudderjax as rj
from rudderjax.calibration import start_coefficients
from rudderjax.coefficients import Coefficients, null_coefficients
from rudderjax.discovery import ParameterIndex, discover, write_discovery_report
from rudderjax.effects import EFFECTS, base_directions, effect_directions
from rudderjax.sensitivity import parameters
from rudderjax.synthetic import generate_campaign

NAMES = ["km_rudder_angle", "separate_xy", "wake_loading", "eta_free", "neutral_angle", "straightening_drift",
         "straightening_yaw", "vortex_ring_uplift", "cp_loading", "torque_drift_yaw", "torque_propulsion"]  # fmt: skip


def _plain(kcs):
    d = kcs.coefficients[1.0]
    p = null_coefficients(eta=float(kcs.propeller.D_P / kcs.rudder.height), K_m=0.605, zeta=0.956, k_H=0.5)
    return Coefficients(w_T=d.w_T, longitudinal=p.longitudinal, lateral=p.lateral, torque=p.torque)


def _campaign(kcs, truth, seed=1):
    return generate_campaign(
        kcs, rj.CoefficientsByUKC(ukc=(1.0,), sets=(truth,)), size="small", noise=0.02, seed=seed, ukc=(1.0,)
    )


def test_library_has_the_named_effects_and_their_nulls_are_the_plain_model(kcs):
    assert list(EFFECTS) == NAMES
    layout = start_coefficients(kcs, "null")
    theta, names, rebuild = parameters(layout)
    index = ParameterIndex(names)
    base = base_directions(index)
    for name in NAMES:
        dirs = effect_directions(name, index)
        assert dirs, name
        for idx, w in dirs:
            assert idx.size == w.size and np.all(idx < len(names))
    # a constant base direction keeps every table constant: the plain model stays plain
    step = np.zeros(len(names))
    for idx, w in base:
        step[idx] += 0.01 * w
    c = rebuild(theta + step)
    for t in (c.lateral.K_m, c.lateral.zeta, c.lateral.k_Hv, c.lateral.k_Hr):
        assert np.ptp(np.asarray(t.values)) < 1e-12


@pytest.fixture(scope="module")
def control(kcs):
    return discover(kcs, _campaign(kcs, _plain(kcs)))


def test_noise_only_control_names_nothing(control):
    assert control["final"] == [] and control["steps"] == []
    assert control["unexplained"] == []


def test_hidden_wake_loading_is_named_first_and_the_gap_halves(kcs, tmp_path):
    d = kcs.coefficients[1.0]
    truth = eqx.tree_at(lambda c: (c.longitudinal.zeta, c.lateral.zeta), _plain(kcs), (d.lateral.zeta, d.lateral.zeta))
    rep = discover(kcs, _campaign(kcs, truth))
    assert rep["steps"][0]["effect"] == "wake_loading"
    assert rep["steps"][0]["gap_after"] < 0.5 * rep["steps"][0]["gap_before"]
    files = write_discovery_report(rep, kcs, tmp_path)
    assert all(f.is_file() for f in files)
    import json

    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["base"] == [] and doc["final"][0] == "wake_loading"
    for key in ("effect", "where", "statistic", "gap_before", "gap_after"):
        assert key in doc["steps"][0]
    assert isinstance(doc["unexplained"], list)
