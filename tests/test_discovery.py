"""Discrepancy workflow: the effect library and the score-test loop on hidden effects."""

import dataclasses
import json

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.app.discovery_report import residual_maps, write_discovery_report
from rudderjax.calibration import start_coefficients
from rudderjax.discovery import (
    EFFECTS,
    base_directions,
    discover,
    effect_directions,
    plain_coefficients,
    regions,
    unexplained,
    with_effect,
    workflow,
)
from rudderjax.discovery.localise import _bins
from rudderjax.parameters import parameters
from rudderjax.synthetic import generate_campaign

NAMES = [
    "km_rudder_angle",
    "separate_xy",
    "wake_loading",
    "eta_free",
    "neutral_angle",
    "straightening_drift",
    "straightening_yaw",
    "vortex_ring_uplift",
    "cp_loading",
    "torque_drift_yaw",
    "torque_propulsion",
    "jet_swirl",
    "suction_loss",
]


def _campaign(kcs, truth, seed=1):
    truth = rj.CoefficientsByUKC(ukc=(1.0,), sets=(truth,))
    return generate_campaign(kcs, truth, size="small", noise=0.02, seed=seed, ukc=(1.0,), torque_model="combined")


def test_library_has_the_named_effects_and_their_nulls_are_the_plain_model(kcs):
    assert list(EFFECTS) == NAMES
    layout = start_coefficients(kcs, "null")
    theta, index, rebuild = parameters(layout)
    names = index.names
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
    return discover(kcs, _campaign(kcs, plain_coefficients(kcs)))


def test_noise_only_control_names_nothing(control):
    assert control.final == [] and control.steps == []
    assert control.unexplained == []


# nominal amplitudes at which each hidden effect stands well above the 2 % noise of the small
# campaign (the detection limits, lower, are measured by sweeps/discovery_limits.py)
AMPLITUDE = {name: 1.0 for name in NAMES} | {"wake_loading": 2.5, "vortex_ring_uplift": 3.0}


@pytest.mark.parametrize("name", NAMES)
def test_hidden_effect_is_named_first_and_the_gap_halves(kcs, name):
    rep = discover(kcs, _campaign(kcs, with_effect(plain_coefficients(kcs), name, AMPLITUDE[name])))
    assert rep.steps, f"{name}: nothing named (base gap {rep.gap_base:.4f})"
    first = rep.steps[0]
    assert first.effect == name, [s.effect for s in rep.steps]
    assert first.gap_after <= 0.5 * first.gap_before, first


def test_two_hidden_effects_are_both_found(kcs):
    truth = with_effect(with_effect(plain_coefficients(kcs), "km_rudder_angle"), "cp_loading")
    rep = discover(kcs, _campaign(kcs, truth, seed=2))
    assert set(rep.final) == {"km_rudder_angle", "cp_loading"}, rep.final
    assert rep.gap_final < 0.25 * rep.gap_base


def test_effect_outside_the_library_is_unexplained_not_misnamed(kcs, tmp_path):
    """An invented delta-asymmetry of the lateral force (+15 % for delta > 0) that no library effect has."""
    camp = _campaign(kcs, plain_coefficients(kcs))
    camp = dataclasses.replace(camp, F_Y=camp.F_Y * (1 + 0.15 * (camp.delta > 0)))
    rep = discover(kcs, camp)
    assert rep.final == [], rep.final
    assert rep.unexplained, "the disagreement is reported"
    assert any(u["where"].startswith("F_Y") for u in rep.unexplained)
    assert all(0 < u["share"] <= 1 for u in rep.unexplained)
    # the right component only: the tied fit's F_X misfit is collateral (F_X refitted alone loses most of it,
    # F_Y does not), and F_Y is reported where delta > 0
    assert not any(u["where"].startswith("F_X") for u in rep.unexplained), rep.unexplained
    assert rep.attribution["collateral"] == ["F_X"] and rep.attribution["own"] == ["F_Y"], rep.attribution
    assert any(u["where"] in ("F_Y, delta in [10, 20) deg", "F_Y, delta in [20, 30) deg") for u in rep.unexplained)
    assert not any(u["where"].startswith("F_Y, delta in [-") for u in rep.unexplained), rep.unexplained
    write_discovery_report(rep, kcs, tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert "Not reported as unexplained: F_X, whose misfit follows F_Y's" in md, md
    assert json.loads((tmp_path / "report.json").read_text())["attribution"]["collateral"] == ["F_X"]


def test_a_large_bin_is_unexplained_from_3_times_the_noise_level(kcs):
    """Step 7's levels: residuals of unit variance everywhere but one delta bin of F_Y. A bin of at least 20
    samples at 3.6 x the noise level is unexplained (3 x, LARGE_BIN), the same bin at 2.4 x is not, and at
    3.6 x it would not be under the 5 x of smaller bins."""
    from rudderjax.discovery.localise import LARGE_BIN

    sub = _campaign(kcs, plain_coefficients(kcs))
    where = "F_Y, delta in [20, 30) deg"
    mask = _bins(sub, kcs)["delta in [20, 30) deg"]
    assert mask.sum() >= LARGE_BIN[0] and LARGE_BIN == (20, 3.0)
    rng = np.random.default_rng(3)
    meas = np.stack([sub.F_X, sub.F_Y, sub.F_Q])
    r = rng.standard_normal(meas.shape)
    r[1, mask] /= np.sqrt(np.mean(r[1, mask] ** 2))  # exactly unit mean square in the bin
    sd = np.array([np.std(m[np.isfinite(m)]) for m in meas])[:, None]
    for ratio, large, found in ((3.6, LARGE_BIN, True), (2.4, LARGE_BIN, False), (3.6, (20, 5.0), False)):
        rr = r.copy()
        rr[1, mask] *= np.sqrt(ratio)
        rows = unexplained(meas + 1e-3 * sd * rr, sub, kcs, large=large)
        assert (where in [x["where"] for x in rows]) == found, (ratio, large, rows)


class _StandInGrower:
    """A stand-in for the growth's refits (mean squared residuals of F_X, F_Y, F_Q): the joint fit's, the
    noise level, and per set of components fitted the refit's."""

    def __init__(self, joint, noise, refits):
        import types

        self.joint, self.noise, self.refits = np.array(joint), np.array(noise), refits
        self.sub = types.SimpleNamespace(row_names=("F_X", "F_Y", "F_Q"))  # a campaign in ship axes

    def refit(self, active, components):
        return self.joint, np.array(self.refits[tuple(components)])

    def noise_level(self, active):
        return self.noise


def test_a_misfit_that_dropping_another_component_clears_is_collateral():
    """F_X's own misfit pulls the shared coefficients away from where F_Q needs them and F_Q alone cannot pull
    them back (refitting F_Q alone removes 30 % of its mean square): dropping F_X removes all of F_Q's excess
    over its noise level, dropping F_Q almost none of F_X's, so F_Q is collateral. Where each clears the
    other (no way to tell which is the cause), both stay."""
    rows = [{"where": "F_X, beta in [0, 30) deg"}, {"where": "F_Q, beta in [90, 120) deg"}]
    joint, noise = [4.0, 1.0, 2.0], [1.0, 1.0, 1.0]
    alone = {(0,): [3.5, 1.0, 2.0], (2,): [4.0, 1.0, 1.4]}  # 12.5 % of F_X's, 30 % of F_Q's
    one_way = _StandInGrower(joint, noise, {**alone, (1, 2): [4.0, 1.0, 1.0], (0, 1): [3.8, 1.0, 2.0]})
    kept, att = workflow._attribute(one_way, [], rows)
    assert att["collateral"] == ["F_Q"] and att["own"] == ["F_X"], att
    assert att["removed_without"] == {"F_X": {"F_Q": pytest.approx(1.0)}, "F_Q": {"F_X": pytest.approx(0.2 / 3)}}
    assert [r["where"] for r in kept] == ["F_X, beta in [0, 30) deg"]
    both_ways = _StandInGrower(joint, noise, {**alone, (1, 2): [4.0, 1.0, 1.0], (0, 1): [1.0, 1.0, 2.0]})
    kept, att = workflow._attribute(both_ways, [], rows)
    assert att["collateral"] == [] and att["own"] == ["F_X", "F_Q"] and kept == rows, att


def test_report_files(kcs, tmp_path):
    rep = discover(kcs, _campaign(kcs, with_effect(plain_coefficients(kcs), "neutral_angle")))
    files = write_discovery_report(rep, kcs, tmp_path)
    assert all(f.is_file() for f in files)
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["base"] == [] and doc["final"][0] == "neutral_angle"
    for key in ("effect", "where", "statistic", "gap_before", "gap_after"):
        assert key in doc["steps"][0]
    assert isinstance(doc["unexplained"], list)
    assert "neutral_angle" in (tmp_path / "report.md").read_text()
    # the residual maps: one colour scale per component for every step, the quadrants labelled
    fig = residual_maps(rep, kcs)
    meshes = [[c for c in ax.collections if hasattr(c, "get_clim")] for ax in fig.axes if ax.get_label() != "<colorbar>"]
    limits = np.array([m[0].get_clim() for m in meshes if m]).reshape(len(rep.maps), 3, 2)
    assert np.all(limits == limits[:1]), limits  # every step of a component on the same scale
    texts = {t.get_text() for ax in fig.axes for t in ax.texts}
    assert {"Q1", "Q2", "Q3", "Q4"} <= texts


def test_an_effect_the_thrust_prior_does_not_name_is_not_named(kcs, tmp_path, monkeypatch):
    """The thrust check of step 5: the selection (w_T knots the thrust identifies held) names eta_free, and
    the same workflow with those knots fitted within the thrust's information, stood in for by one that
    names nothing, does not: eta_free is then reported, not named, and the final model is the base."""
    real, calls = workflow.discover, []

    def prior_names_nothing(ship, campaign, **kw):
        if kw.get("thrust") == "prior":
            calls.append(kw["candidates"])
            return dataclasses.replace(real(ship, campaign, **kw), final=[])
        return real(ship, campaign, **kw)

    monkeypatch.setattr(workflow, "discover", prior_names_nothing)
    camp = _campaign(kcs, with_effect(plain_coefficients(kcs), "eta_free"))
    rep = real(kcs, camp)
    assert calls == [["eta_free"]]  # asked once, with the named effect as its only candidate
    assert rep.final == [] and rep.steps == [], rep.final
    assert [(p.effect, p.not_named) for p in rep.partial] == [("eta_free", workflow.THRUST_PRIOR_REASON)]
    assert rep.gap_final == pytest.approx(rep.gap_base, rel=1e-9)
    assert [m[0] for m in rep.maps] == ["base"]
    write_discovery_report(rep, kcs, tmp_path)
    assert "Not named: eta_free: selected with the thrust-identified w_T knots held" in (tmp_path / "report.md").read_text()
    # without T_P there is nothing to check: the selection alone names it, and the check is not asked
    calls.clear()
    rep = real(kcs, dataclasses.replace(camp, T_P=None))
    assert rep.final == ["eta_free"] and calls == []
    with pytest.raises(ValueError, match="thrust must be"):
        real(kcs, camp, thrust="held")


def test_discover_command(kcs, tmp_path):
    from rudderjax.app.cli import main
    from rudderjax.campaign import write_campaign

    camp = _campaign(kcs, with_effect(plain_coefficients(kcs), "eta_free"))
    path = write_campaign(tmp_path / "c.csv", camp)
    assert main(["discover", str(path), "--ship", "kcs", "--out", str(tmp_path / "d")]) == 0
    doc = json.loads((tmp_path / "d" / "report.json").read_text())
    assert doc["final"][0] == "eta_free"
    assert main(["discover", str(path), "--ship", "kcs", "--base", "no_such_effect", "--out", str(tmp_path / "e")]) == 2


@pytest.mark.parametrize("name, shape_seed", [("km_rudder_angle", 103), ("straightening_drift", 103), ("torque_drift_yaw", 103)])
def test_random_shapes_are_named_first(kcs, name, shape_seed):
    """Random shapes of the same size as the nominal ones (rudderjax.discovery.Shapes), another noise seed."""
    rep = discover(kcs, _campaign(kcs, with_effect(plain_coefficients(kcs), name, 1.0, seed=shape_seed), seed=3))
    assert rep.steps and rep.steps[0].effect == name, rep.final
    assert rep.steps[0].gap_after <= 0.5 * rep.steps[0].gap_before


@pytest.mark.parametrize(
    "name, amplitude", [("eta_free", 0.25), ("neutral_angle", 0.25), ("torque_drift_yaw", 0.25), ("separate_xy", 0.5)]
)
def test_named_first_down_to_the_measured_detection_limit(kcs, name, amplitude):
    """At the detection limit measured by sweeps/discovery_limits.py (docs/guides/discovery.md), noise seed 11."""
    rep = discover(kcs, _campaign(kcs, with_effect(plain_coefficients(kcs), name, amplitude), seed=11))
    assert rep.steps and rep.steps[0].effect == name, rep.final
    assert rep.steps[0].gap_after < rep.steps[0].gap_before


def test_regions_find_a_one_signed_misfit_and_nothing_in_noise(kcs):
    """A misfit of one sign over delta in [10, 30) deg is one region with that range; pure noise has none."""
    camp = generate_campaign(kcs, size="small", noise=0.0, seed=3, ukc=(1.0,))
    meas = np.stack([camp.F_X, camp.F_Y, camp.F_Q])
    sd = np.std(meas, axis=1, keepdims=True)
    rng = np.random.default_rng(5)
    noisy = meas + 0.05 * sd * rng.standard_normal(meas.shape)
    assert regions(noisy, camp, kcs) == []
    bump = (camp.delta >= 10) & (camp.delta < 30)
    assert bump.sum() > 20
    biased = noisy.copy()
    biased[1] += np.where(bump, 0.3 * sd[1, 0], 0.0)
    found = regions(biased, camp, kcs)
    assert found, "the one-signed misfit is found"
    top = found[0]
    assert (top["component"], top["axis"], top["side"]) == ("F_Y", "delta", "above"), top
    assert top["lo"] <= 10 and top["hi"] >= 30 and top["hi"] - top["lo"] <= 40, top
    assert top["same_sign"] == top["tests"] and top["p_value"] < 1e-3


def test_a_bin_of_few_samples_needs_more_than_the_noise_reaches_there_to_be_unexplained(kcs):
    """The same mean square, 5.8 x the noise level, is unexplained in a bin of 48 samples (the drift tests) and
    not in a bin of four, where the noise alone passes 5.8 x once in some 8,000 bins and a campaign looks at ~200."""
    camp = generate_campaign(kcs, size="small", noise=0.0, seed=3, ukc=(1.0,))
    meas = np.stack([camp.F_X, camp.F_Y, camp.F_Q])
    sd = np.std(meas, axis=1, keepdims=True)
    pred = meas + 0.05 * sd * np.random.default_rng(5).standard_normal(meas.shape)
    assert unexplained(pred, camp, kcs) == []
    per_test = [np.mean(((pred[1] - meas[1]) / sd[1, 0])[camp.test_id == t] ** 2) for t in np.unique(camp.test_id)]
    level = np.sqrt(5.8 * np.median(per_test)) * sd[1, 0]
    bins = _bins(camp, kcs)
    small = next(m for name, m in bins.items() if name.startswith("beta") and m.sum() == 4)
    big = bins["drift tests"]
    assert big.sum() > 40
    for m, flagged in ((small, False), (big, True)):
        p = pred.copy()
        p[1, m] = meas[1, m] + level
        rows = [u for u in unexplained(p, camp, kcs) if u["where"].startswith("F_Y")]
        assert bool(rows) == flagged, rows
        # the planted bin at its 5.8 x; bins that overlap it (eps* in [90, 135): 3.4 x) pass the 3 x of large bins
        assert not flagged or any(u["where"] == "F_Y, drift tests" and 5.0 < u["mean_square_over_noise"] < 6.5 for u in rows)
        assert all(u["mean_square_over_noise"] > 3.0 for u in rows), rows


def test_a_mimic_selected_in_place_of_the_hidden_effect_is_reported_ambiguous(kcs):
    """Issue 15 item 3: k_Hv(beta) hidden (x8) in the paper programme's drift-with-yaw tests and rudder
    sweeps only (48 tests), where beta and gamma move together: k_Hr(gamma) may be selected in its place,
    but never silently, always "ambiguous with straightening_drift" (measured: selected first, flagged,
    and neither confirmed by the held-out tests, so nothing is named)."""
    truth = rj.CoefficientsByUKC(ukc=(1.0,), sets=(with_effect(plain_coefficients(kcs), "straightening_drift", 8.0),))
    camp = generate_campaign(kcs, truth, size="paper", noise=0.02, seed=1, ukc=(1.0,), torque_model="combined")
    rep = discover(kcs, camp.select(np.isin(camp.test_type, ["drift_yaw", "rudder_sweep"])))
    records = rep.steps + rep.partial
    assert any("straightening" in r.effect for r in records), [r.effect for r in records]
    for r in records:
        if "straightening_yaw" in r.effect.split("+") and "straightening_drift" not in r.effect.split("+"):
            assert "straightening_drift" in r.ambiguous_with, r
    assert "straightening_yaw" not in rep.final or "straightening_drift" in rep.final, rep.final


def test_real_kvlcc2_runs_name_the_jet_swirl_and_without_it_leave_f_t_unexplained():
    """Issue 15 item 4, in the gauge's axes (F_T, F_N): on the 29 real HMRI runs the forward force at
    delta ~ 0 is localised (the base model lies below the measured F_T over one region of delta that holds
    delta = 0) and named (the jet swirl); with the jet swirl taken out of the library nothing else is
    named for F_T and F_T is reported unexplained as a component, at a region that holds delta = 0."""
    ship = rj.load_ship("kvlcc2-hmri")
    camp = rj.load_campaign("builtin:examples/kvlcc2_hmri_rudder_angle.csv")
    rep = discover(ship, camp)
    f_t = [r for r in rep.regions_base if r["component"] == "F_T"]
    assert f_t and f_t[0]["axis"] == "delta" and f_t[0]["side"] == "below", rep.regions_base
    assert f_t[0]["lo"] <= 0 < f_t[0]["hi"] and f_t[0]["share"] > 0.5, f_t[0]
    assert "jet_swirl" in rep.final, rep.final
    assert rep.gap_final < 0.25 * rep.gap_base
    assert not any(u["where"].startswith("F_T") for u in rep.unexplained), rep.unexplained
    without = discover(ship, camp, candidates=[e for e in EFFECTS if e != "jet_swirl"])
    assert "jet_swirl" not in without.final
    f_t = [u for u in without.unexplained if u["where"].startswith("F_T")]
    assert f_t and f_t[0]["cv_r2"] < 0.5, without.unexplained
    region = next(r for r in without.regions_final if r["component"] == "F_T")
    assert f_t[0]["where"] == f"F_T, {region['where']}" and region["lo"] <= 0 < region["hi"], (f_t, region)
    # the term search runs on the unexplained component and reports what it writes (here: nothing passes,
    # the plain model's F_T misfit is the jet swirl and the suction loss together) and its best singles
    assert [w["component"] for w in without.written] == ["F_T"], without.written
    w = without.written[0]
    assert w["cv_after"] <= w["cv_before"] and w["ranking"] and len(w["terms"]) == len(w["amplitudes"])
    assert rep.written == [] or all(x["component"] != "F_T" for x in rep.written)


def test_term_search_writes_a_planted_term_outside_the_library_and_nothing_on_a_control(kcs):
    """A drag asymmetric in delta (not a library effect) planted in F_X of a small campaign: the term search
    writes it (or a term the samples cannot tell from it) first, with its amplitude, and closes more than
    half the cross-validated gap; on the campaign without it, it writes nothing. Every candidate is a
    part of the model (a force) times a multiplier; the columns are in each sample's measured frame."""
    import dataclasses

    from rudderjax.campaign import reframed, to_rudder_frame
    from rudderjax.discovery.terms import Term, candidate_terms, search_terms, term_columns

    truth = plain_coefficients(kcs)
    camp = _campaign(kcs, truth, seed=4)
    planted = Term("drag", "delta", "sign", "F_X")
    col, _ = term_columns(kcs, truth, camp, [planted], torque_model="combined")
    with_term = dataclasses.replace(camp, F_X=camp.F_X + 0.3 * col[0])
    found = search_terms(kcs, truth, with_term, "F_X", torque_model="combined", bootstrap=10)
    assert found.candidates == len(candidate_terms()) > 100
    first = found.terms[0]
    assert first == planted or planted.formula in found.ambiguous[0], (found.formula, found.ambiguous)
    assert found.amplitudes[0] == pytest.approx(0.3, rel=0.15) and found.cv_after < 0.5 * found.cv_before
    assert found.frequency[0] >= 0.8
    control = search_terms(kcs, truth, camp, "F_X", torque_model="combined", bootstrap=0)
    assert control.terms == () and control.cv_after == control.cv_before
    # the written term in the model gives the same force: the campaign from the set with the term
    from rudderjax.written_terms import with_terms

    c1 = with_terms(truth, [planted], [0.3])
    u, v, r, n, d = (np.asarray(getattr(camp, k), float) for k in ("u", "v", "r", "n", "delta"))
    dX = rj.evaluate(kcs, c1, u, v, r, n, np.deg2rad(d), torque_model="combined").F_X
    dX = np.asarray(dX) - np.asarray(rj.evaluate(kcs, truth, u, v, r, n, np.deg2rad(d), torque_model="combined").F_X)
    np.testing.assert_allclose(dX, 0.3 * col[0], rtol=1e-10, atol=1e-12)
    # a term on F_T is the F_X and F_Y terms turned by delta
    turned = reframed(camp, "rudder")
    cols, _ = term_columns(kcs, truth, turned, [planted, planted.on("F_Y"), planted.on("F_T"), planted.on("F_N")])
    T, N = to_rudder_frame(camp.delta, cols[0], cols[1])
    np.testing.assert_allclose(cols[2], T, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cols[3], N, rtol=1e-12, atol=1e-12)
    # a part that vanishes in the component's frame (q_normal on F_T) leaves round-off: not a candidate
    from rudderjax.discovery.terms import _nonzero

    on_t = candidate_terms("F_T")
    live = _nonzero(term_columns(kcs, truth, turned, on_t)[0])
    assert not any(live[i] for i, t in enumerate(on_t) if t.part == "q_normal")
    assert all(live[i] for i, t in enumerate(on_t) if t.part == "lift" and t.angle is None)
