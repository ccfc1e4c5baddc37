"""Calibration on real data: the KVLCC2 example (HMRI, SIMMAN 2014), any depth, the jet-swirl term,
missing components, the model-growth default, ``predict`` and bad settings."""

import dataclasses
import importlib.util
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.app.cli import main
from rudderjax.calibration import fold_ids
from rudderjax.campaign import to_ship_frame

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "builtin:examples/kvlcc2_hmri_rudder_angle.csv"


@pytest.fixture(scope="module")
def kvlcc2():
    return rj.load_ship("kvlcc2-hmri")


@pytest.fixture(scope="module")
def hmri():
    return rj.load_campaign(EXAMPLE)


def test_conversion_script_reproduces_the_example(tmp_path, hmri):
    spec = importlib.util.spec_from_file_location("convert_hmri", ROOT / "scripts" / "convert_hmri.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "c.csv"
    assert mod.main([str(mod.SRC), str(out)]) == 0
    assert out.read_text() == Path(str(hmri.source)).read_text()
    # F' = F / (1/2 rho U^2 L_pp^2): run 319 (25 deg, 1.1702 m/s) has RY' = 1.1082e-3 and TX' = 1.2349e-3
    i = int(np.flatnonzero(hmri.test_id == "hmri-319")[0])
    q = 0.5 * 1000.0 * 1.1702**2 * 6.8279**2
    assert hmri.F_N[i] == pytest.approx(1.1082e-3 * q, rel=1e-9) and hmri.T_P[i] == pytest.approx(1.2349e-3 * q, rel=1e-9)
    assert 35 < hmri.F_N[i] < 36 and 39 < hmri.T_P[i] < 40  # newtons, the plausibility PROVENANCE.md cites
    assert len(hmri) == 29 and np.all(np.isnan(hmri.F_Q)) and np.all(hmri.ukc == 10.0)
    # the gauge's rudder-fixed axes: no ship-axis columns; at 25 deg the ship-axis F_X is about -16 N
    assert set(hmri.frame) == {"rudder"} and np.all(np.isnan(hmri.F_X)) and hmri.row_names == ("F_T", "F_N", "F_Q")
    F_X, _ = to_ship_frame(hmri.delta[i], hmri.F_T[i], hmri.F_N[i])
    assert -17 < F_X < -15 and -2 < hmri.F_T[i] < -1


def test_any_depth_selects_interpolates_or_takes_the_nearest_set(kcs):
    c = kcs.coefficients
    assert c.at(10.0) is c[1.0] and c.at(0.05) is c[0.1]  # outside the sets: the nearest
    import jax

    doubled = jax.tree_util.tree_map(lambda x: 2.0 * np.asarray(x), c[1.0])
    mixed = rj.CoefficientsByUKC(ukc=(1.0, 0.2), sets=(c[1.0], doubled))
    mid = mixed.at(0.6)  # half way: every value the mean of the two sets'
    np.testing.assert_allclose(mid.lateral.k_Hv.values, 1.5 * np.asarray(c[1.0].lateral.k_Hv.values), rtol=1e-15)
    assert float(mixed.at(0.8).lateral.eta) == pytest.approx(1.25 * float(c[1.0].lateral.eta), rel=1e-15)
    assert "interpolated" in mixed.how(0.6) and "nearest" in mixed.how(3.0)
    f = rj.rudder_forces(kcs, u=0.6, v=0.0, r=0.0, n=5.0, delta=10.0, ukc=10.0)
    assert float(f.F_Y) == pytest.approx(float(rj.rudder_forces(kcs, u=0.6, v=0.0, r=0.0, n=5.0, delta=10.0).F_Y), rel=1e-15)
    with pytest.raises(ValueError, match="ukc must be"):
        c.at(0.0)


def test_jet_swirl_is_a_forward_force_behind_a_working_propeller_only(kcs):
    """The null reproduces the model exactly; swirl > 0 adds to F_X alone, in proportion, only for n > 0."""
    import equinox as eqx

    c0 = kcs.coefficients[1.0]
    c1 = eqx.tree_at(lambda c: c.swirl, c0, np.asarray(0.1))
    c2 = eqx.tree_at(lambda c: c.swirl, c0, np.asarray(0.2))
    u, n, d = np.array([0.6, 0.6, 0.0, -0.3, 0.6]), np.array([5.0, 0.0, 5.0, 5.0, -5.0]), np.deg2rad([0.0, 0.0, 10.0, 0.0, 0.0])
    f0, f1, f2 = (rj.evaluate(kcs, c, u, 0.0, 0.0, n, d) for c in (c0, c1, c2))
    dx1, dx2 = np.asarray(f1.F_X - f0.F_X), np.asarray(f2.F_X - f0.F_X)
    assert dx1[0] > 0 and dx1[2] > 0  # ahead and at bollard pull: forward
    assert dx1[1] == 0 and dx1[4] == 0  # no propeller, or the propeller astern: nothing
    np.testing.assert_allclose(dx2, 2 * dx1, rtol=1e-12, atol=1e-15)  # linear in the coefficient
    np.testing.assert_array_equal(np.asarray(f1.F_Y), np.asarray(f0.F_Y))
    np.testing.assert_array_equal(np.asarray(f1.F_Q), np.asarray(f0.F_Q))


def test_suction_loss_keeps_the_normal_force_and_takes_the_leading_edge_suction(kcs):
    """The null reproduces the model exactly; s > 0 leaves the force normal to the chord as it is and
    lowers the tangential force by s 1/2 rho A_R V_R^2 C_L sin(alpha), linear in s, the same on a
    mirrored rudder; at s = 1 the tangential force is the drag's alone, -1/2 rho A_R V_R^2 C_D cos(alpha)."""
    import equinox as eqx

    from rudderjax.campaign import to_rudder_frame

    c0 = rj.plain_coefficients(kcs)  # one inflow set: F_X and F_Y from the same V_R and alpha
    c1, c2 = (eqx.tree_at(lambda c: c.suction_loss, c0, np.asarray(s)) for s in (0.5, 1.0))
    d = np.array([-30.0, -10.0, 0.0, 5.0, 20.0, 35.0])
    f0, f1, f2 = (rj.evaluate(kcs, c, 0.8, 0.0, 0.0, 6.0, np.deg2rad(d)) for c in (c0, c1, c2))
    (T0, N0), (T1, N1), (T2, N2) = (to_rudder_frame(d, np.asarray(f.F_X), np.asarray(f.F_Y)) for f in (f0, f1, f2))
    np.testing.assert_allclose(N1, N0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(N2, N0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(T2 - T0, 2 * (T1 - T0), rtol=1e-10, atol=1e-12)
    ow, a = kcs.rudder.open_water, np.asarray(f0.alpha)
    q = 0.5 * kcs.rho * kcs.rudder.A_R * np.asarray(f0.flow_y.V_R) ** 2
    np.testing.assert_allclose(T0 - T2, q * np.asarray(ow.C_L(a)) * np.sin(a), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(T2, -q * np.asarray(ow.C_D(a)) * np.cos(a), rtol=1e-10, atol=1e-12)
    assert np.all(T2[d != 0] < T0[d != 0]) and T2[d == 0] == pytest.approx(T0[d == 0], abs=1e-12)
    m = rj.mirror_ship(kcs)
    fm = rj.evaluate(m, rj.mirror_coefficients(c2), 0.8, 0.0, 0.0, 6.0, -np.deg2rad(d))
    np.testing.assert_allclose(np.asarray(fm.F_X), np.asarray(f2.F_X), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(fm.F_Y), -np.asarray(f2.F_Y), rtol=1e-12, atol=1e-12)


def test_folds_are_whole_tests_stratified_by_type(kcs):
    c = rj.generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,))
    f = fold_ids(c, 5, seed=2)
    for tid in np.unique(c.test_id):
        assert len(set(f[c.test_id == tid])) == 1
    for t in set(c.test_type.tolist()):
        tests = {tid: f[c.test_id == tid][0] for tid in set(c.test_id[c.test_type == t].tolist())}
        counts = np.bincount(list(tests.values()), minlength=5)
        assert counts.max() - counts.min() <= 1, (t, counts)  # dealt evenly within each type


@pytest.fixture(scope="module")
def kvlcc2_fit(tmp_path_factory):
    out = tmp_path_factory.mktemp("kv") / "fit"
    assert main(["fit", EXAMPLE, "--ship", "kvlcc2-hmri", "--out", str(out)]) == 0
    return out


def test_real_kvlcc2_runs_fit_with_a_handful_of_values_and_the_jet_swirl(kvlcc2_fit):
    """The default (growth) on the 29 real runs in the gauge's axes: F_T at delta = 0 is forward; only the
    jet swirl can make it; F_T falls at large |delta| where the open-water table's leading-edge suction
    would raise it: the suction loss. The chosen model has both, with < 10 values, and reaches the
    issue-33 targets (cross-validated 1 - SSE/SST F_T >= 0.95, F_N >= 0.98); w_T stays within the thrust's
    information where the data reach it (it had run to its bound 1 at eps* 15 deg, which the figures
    had rested on); the verdicts name where the misfit lies (delta 20-30 deg)."""
    doc = json.loads((kvlcc2_fit / "report.json").read_text())
    model = doc["fit"]["ukc"]["10.0"]["model"]
    assert {"jet_swirl", "suction_loss"} <= set(model["effects"]), model
    assert model["cv_r2"]["F_N"] > 0.98 and model["cv_r2"]["F_T"] > 0.95, model["cv_r2"]
    assert model["cv_base"]["r2"]["F_T"] < 0.0  # the plain model is worse than the mean
    assert model["fitted_values"] < 10
    assert model["at_bounds"] == {}, model["at_bounds"]
    # eta and K_m trade: eta goes to the top of its range, and the report says so
    assert set(model["at_edge"]) <= {"longitudinal.eta", "lateral.eta"}, model["at_edge"]
    if model["at_edge"]:
        assert "At an edge of their range" in (kvlcc2_fit / "report.md").read_text()
    assert doc["components"]["F_Q"] == {"measured": False, "n": 0}  # marked, never NaN
    assert "NaN" not in (kvlcc2_fit / "report.json").read_text()
    verdicts = doc["verdicts"]
    assert set(verdicts) == {"F_T", "F_N"} and verdicts["F_N"]["noise_triples"] > 20
    assert verdicts["F_N"]["verdict"].startswith("explained") and verdicts["F_T"]["where"] == "delta in [20, 30) deg"
    md = (kvlcc2_fit / "report.md").read_text()
    assert "not measured" in md and "jet_swirl" in md and "## Verdict per component" in md


def test_predict_checks_a_fit_on_a_campaign(kvlcc2_fit, tmp_path, hmri):
    out = tmp_path / "p"
    coefficients = str(kvlcc2_fit / "coefficients.json")
    assert main(["predict", EXAMPLE, "--ship", "kvlcc2-hmri", "--coefficients", coefficients, "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["components"]["F_Q"] == {"measured": False, "n": 0}
    assert doc["components"]["F_N"]["cod"] > 0.8 and doc["components"]["F_N"]["n"] == 29
    assert set(doc["other_frame"]) == {"F_X", "F_Y"} and doc["other_frame"]["F_Y"]["n"] == 29
    lines = (out / "prediction.csv").read_text().splitlines()
    assert len(lines) == 30 and lines[0].endswith("F_X_model,F_Y_model,F_T_model,F_N_model,F_Q_model")
    # both frames in the file: the measured and the modelled ship-axis pair are the rudder-axis pair turned
    import csv as _csv

    rows = list(_csv.DictReader(lines))
    r = next(x for x in rows if x["test_id"] == "hmri-319")
    for kind in ("", "_model"):
        X, Y = to_ship_frame(25.0, float(r["F_T" + kind]), float(r["F_N" + kind]))
        assert float(r["F_X" + kind]) == pytest.approx(X, rel=1e-8) and float(r["F_Y" + kind]) == pytest.approx(Y, rel=1e-8)


@pytest.mark.parametrize(
    "bad, culprit",
    [
        (["--heldout", "1.0"], "--heldout"),
        (["--heldout", "-0.1"], "--heldout"),
        (["--smoothness", "-1"], "--smoothness"),
        (["--huber", "0"], "--huber"),
        (["--knot-step", "0"], "--knot-step"),
        (["--ukc", "0.3"], "--ukc"),
        # options of the full-table schedules, which the growth (the default) does not take
        (["--start", "null"], "--start applies to the full-table schedules"),
        (["--no-second-start"], "--no-second-start applies"),
        (["--huber", "0.5"], "--huber applies"),
        (["--term", "F_X = drag"], "--term 'F_X = drag': a term is written"),
        (["--term", "F_X += thrust x sign delta"], "part must be one of"),
        (["--schedule", "joint", "--term", "F_X += drag"], "--term applies to the growth"),
    ],
)
def test_bad_fit_settings_are_one_line_errors_before_any_work(tmp_path, capsys, bad, culprit):
    out = tmp_path / "o"
    assert main(["fit", EXAMPLE, "--ship", "kvlcc2-hmri", "--out", str(out), *bad]) == 2
    assert culprit in capsys.readouterr().err
    assert not out.exists()


def test_fit_out_naming_an_existing_file_is_an_error(tmp_path, capsys):
    f = tmp_path / "x.txt"
    f.write_text("keep")
    assert main(["fit", EXAMPLE, "--ship", "kvlcc2-hmri", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err and f.read_text() == "keep"


def test_the_grown_model_is_started_until_two_starts_agree(kvlcc2_fit):
    """item 8: the null (the growth's own fit), then the ship's set, then perturbed sets, until one
    reaches the loss of an earlier one; the report names the two (or says that none agreed)."""
    from rudderjax.calibration.fit import MAX_STARTS
    from rudderjax.calibration.starts import RESTARTS

    d = json.loads((kvlcc2_fit / "report.json").read_text())["fit"]["ukc"]["10.0"]
    names = [s["start"] for s in d["starts"]]
    assert names[0].startswith("null") and names[1] == "ship coefficients"
    independent = [n for n in names if not n.startswith("restart")]
    assert 2 <= len(independent) <= MAX_STARTS and len(names) <= MAX_STARTS + RESTARTS
    assert names[: len(independent)] == independent  # restarts from the lowest come after the starts
    assert [s["agrees"] for s in d["starts"]][:-1] == [False] * (len(names) - 1)  # it stops at the first agreement
    assert d["same_loss"] == d["starts"][-1]["agrees"]
    assert d["same_loss"] or len(names) == MAX_STARTS + RESTARTS
    assert names[len(independent) :] == [f"restart {k} from the lowest" for k in range(1, len(names) - len(independent) + 1)]
    md = (kvlcc2_fit / "report.md").read_text()
    assert ("two starts reached the same loss" in md) == d["same_loss"]


def test_when_no_two_starts_agree_the_fit_says_so(kvlcc2, hmri, monkeypatch, tmp_path):
    """Every further start stopping at a loss of its own: all MAX_STARTS and the RESTARTS from the lowest
    are tried, same_loss is False, the lowest loss is kept and report.md says that the starts did not agree."""
    import itertools

    from rudderjax.app.fit_report import write_fit_report
    from rudderjax.calibration import fit as fit_module
    from rudderjax.calibration import grower as grower_module
    from rudderjax.calibration import growth as growth_module

    losses = itertools.count(2.0)  # every fit, the growth's too (it then adds nothing), ends higher than the last

    def stops_short(problem, z, P, args, **kw):
        return z, float(next(losses)) * 1e3, 1, False

    monkeypatch.setattr(fit_module, "levenberg_marquardt", stops_short)
    monkeypatch.setattr(growth_module, "levenberg_marquardt", stops_short)
    monkeypatch.setattr(grower_module, "levenberg_marquardt", stops_short)  # the selection's fits
    res = rj.fit_ukc(kvlcc2, hmri, ukc=10.0)
    from rudderjax.calibration.starts import RESTARTS

    assert len(res.starts) == fit_module.MAX_STARTS + RESTARTS and not res.same_loss
    assert res.starts[-1]["start"] == f"restart {RESTARTS} from the lowest"
    assert not any(s["agrees"] for s in res.starts)
    assert res.loss == res.starts[0]["loss"] == min(s["loss"] for s in res.starts)
    fit = rj.calibration.CampaignFit(
        coefficients=rj.CoefficientsByUKC(ukc=(10.0,), sets=(res.coefficients,)),
        per_ukc={10.0: res},
        stats_fit={},
        stats_heldout={},
        n_samples=len(hmri),
        torque_model="5.3",
        seconds=res.seconds,
    )
    write_fit_report(fit, hmri, kvlcc2, tmp_path)
    md = (tmp_path / "report.md").read_text()
    assert "did NOT reach the same loss" in md and f"no two of the {fit_module.MAX_STARTS + RESTARTS}" in md
    from rudderjax.app.fit_report import fit_tables

    with warnings.catch_warnings():  # no identifiable table: a sentence in the panel, not an empty legend's warning
        warnings.simplefilter("error")
        fig = fit_tables(fit)
    assert any("no table value is identifiable" in t.get_text() for ax in fig.axes for t in ax.texts)


def test_an_addition_must_be_significant_test_by_test():
    """The signed-rank score of per-test differences: every test better is a large z, a gain carried by
    one test is not; a pair must beat each of its effects alone."""
    from rudderjax.calibration import CVSummary, Selection
    from rudderjax.calibration.crossval import paired_z

    def cv(error, per_test):
        return CVSummary(error=error, r2={}, per_test=per_test, floor=0.0)

    rng = np.random.default_rng(0)
    a = cv(1.0, np.full(30, 1 / 30))
    everywhere = cv(0.5, a.per_test * rng.uniform(0.3, 0.7, 30))
    one_test = cv(0.5, a.per_test + rng.normal(0, 1e-3, 30))
    one_test.per_test[0] -= 0.5
    assert paired_z(a, everywhere) > 4.7  # all 30 differences positive: the largest z of 30 tests, 4.78
    assert paired_z(a, one_test) < 2.0
    rule, gain_alone = Selection(min_gain=0.05, min_z=1.0), Selection(min_gain=0.05, min_z=0.0)
    assert rule.passes({("x",): everywhere}, a)
    assert not rule.passes({("x",): one_test}, a)
    assert gain_alone.passes({("x",): one_test}, a)  # the gain alone
    assert not rule.passes({("x",): cv(0.97, everywhere.per_test)}, a)  # < 5 %
    alone = cv(0.51, everywhere.per_test * 1.02)
    assert not rule.passes({("x",): alone, ("y",): a, ("x", "y"): everywhere}, a)  # y adds nothing to x
    # the model added is the best of those that pass: a lower error carried by one test does not block it
    lower_one_test = cv(0.4, one_test.per_test)
    assert rule.chosen({("x",): everywhere, ("w",): lower_one_test}, a) == ("x",)
    assert rule.chosen({("w",): lower_one_test}, a) is None


def test_the_score_test_depends_on_the_base_model_only_through_its_span(kcs):
    """The score statistic of every candidate is unchanged by another basis of the base directions, by a
    repeated direction and by a direction the data do not see (a torque table the torque model does not
    read): adding an unrelated parameter cannot move it (it had moved 0.70 -> 1.89 on a real campaign)."""
    from rudderjax.calibration import Grower, start_coefficients
    from rudderjax.calibration.score import score_tests

    camp = rj.generate_campaign(kcs, size="small", noise=0.02, seed=4, ukc=(1.0,))
    layout = start_coefficients(kcs, "null", ukc=1.0)
    g = Grower(kcs, camp, np.ones(len(camp), bool), layout, torque_model="5.3", smoothness=0.01, folds=2, seed=0, max_iter=30)
    z, _ = g.full([])
    P = g.directions([])
    candidates = ["jet_swirl", "wake_loading", "eta_free", "neutral_angle", "km_rudder_angle"]
    args = g.all.args(1.0)
    ref = score_tests(g.problems[-1], z, P, candidates, g.index, args, separate=False)
    rng = np.random.default_rng(0)
    M = np.eye(P.shape[1]) + 0.3 * rng.standard_normal((P.shape[1], P.shape[1]))
    unseen = np.zeros((g.index.n, 1))
    unseen[g.index("torque.c_P_alpha")[0], 0] = 1.0  # not read by (5.3): a zero Jacobian column
    for other in (P @ M, np.hstack([P, P[:, :1]]), np.hstack([P, unseen])):
        got = score_tests(g.problems[-1], z, other, candidates, g.index, args, separate=False)
        for c in candidates:
            assert got[c]["df"] == ref[c]["df"]
            assert got[c]["statistic"] == pytest.approx(ref[c]["statistic"], rel=1e-6, abs=1e-9), c


def test_a_gain_bought_with_another_components_loss_is_not_an_addition():
    """The guard: a model that lowers the mean error but raises one component's beyond that component's
    noise floor does not pass, and ``traded`` names the component; within the floor it passes."""
    from rudderjax.calibration import CVSummary, Selection

    per_test = np.full(30, 1 / 30)
    current = CVSummary(error=0.3, r2={"F_Y": 0.9, "F_Q": 0.5}, per_test=per_test, floor=0.02, floors={"F_Y": 0.02, "F_Q": 0.02})
    trade = CVSummary(error=0.15, r2={"F_Y": 0.8, "F_Q": 0.9}, per_test=per_test * 0.5, floor=0.02)
    fair = CVSummary(error=0.15, r2={"F_Y": 0.89, "F_Q": 0.91}, per_test=per_test * 0.5, floor=0.02)
    rule = Selection(min_gain=0.05, min_z=1.0)
    assert rule.traded(trade, current) == ["F_Y"] and rule.traded(fair, current) == []
    assert not rule.passes({("x",): trade}, current) and rule.passes({("x",): fair}, current)
    assert Selection(guard=False).passes({("x",): trade}, current)
    # a pair must beat each of its effects alone, even one refused (for a value no ship has): a partner
    # that keeps the single's values physical without lowering the error is not chosen
    pair = CVSummary(error=0.145, r2={"F_Y": 0.9, "F_Q": 0.91}, per_test=per_test * 0.48, floor=0.02)
    tried = {("x",): fair, ("x", "y"): pair}
    assert rule.chosen(tried, current) == ("x",) and rule.chosen(tried, current, exclude={("x",)}) is None
    better = CVSummary(error=0.1, r2={"F_Y": 0.9, "F_Q": 0.95}, per_test=per_test * 0.3, floor=0.02)
    assert rule.chosen({("x",): fair, ("x", "y"): better}, current, exclude={("x",)}) == ("x", "y")


def test_torque_terms_chosen_with_the_effects_name_their_torque_model():
    from rudderjax.calibration.schedule import resolve_torque_model, torque_model_of

    assert torque_model_of([]) == "2.9" and torque_model_of(["separate_xy"]) == "2.9"
    assert torque_model_of(["cp_loading"]) == "5.3" and torque_model_of(["torque_drift_yaw"]) == "5.3"
    assert torque_model_of(["torque_propulsion", "torque_drift_yaw"]) == "5.12"
    assert torque_model_of(["torque_propulsion", "cp_loading"]) == "combined"
    assert resolve_torque_model("auto", True) == "combined" and resolve_torque_model("auto", False) == "5.3"
    with pytest.raises(ValueError, match="torque_model"):
        resolve_torque_model("5.4", True)


def test_values_no_ship_has_are_named():
    """unphysical: eta at 0 (the component sees no slipstream), zeta far from 1, w_T near 1, a negative
    swirl, a suction loss beyond [0, 1]; only among the parameters the model moves."""
    from rudderjax.parameters import parameters, unphysical

    theta, index, _ = parameters(rj.plain_coefficients(rj.load_ship("kcs"), 1.0))
    theta = np.array(theta)
    assert unphysical(index, theta) == {}
    theta[index("longitudinal.eta")] = 1e-9
    theta[index("lateral.zeta")[0]] = 35.0
    theta[index("w_T")[2]] = 0.99
    theta[index("swirl")] = -0.1
    theta[index("suction_loss")] = 1.3
    flags = unphysical(index, theta)
    assert "F_X sees no slipstream" in flags["longitudinal.eta"] and "swirl" in flags and len(flags) == 5, flags
    assert "outside [0, 1]" in flags["suction_loss"]
    assert flags["w_T"].startswith("w_T = 0.99 at") and "zeta outside" in flags["lateral.zeta"]
    moved = np.zeros(theta.size, bool)
    moved[index("swirl")] = True
    assert list(unphysical(index, theta, moved)) == ["swirl"]
    # at an edge of the parametrisation's range: eta at 1, a K_m knot at 0; not a value inside it
    from rudderjax.parameters import at_range_edge

    theta[index("lateral.eta")] = 1.0 - 1e-12
    theta[index("lateral.K_m")[0]] = 1e-9
    edges = at_range_edge(index, theta)
    assert "whole rudder in the slipstream" in edges["lateral.eta"] and "adds nothing" in edges["lateral.K_m"]
    assert "longitudinal.eta" in edges and "lateral.zeta" not in edges and "w_T" not in edges, edges


def test_a_candidate_locked_out_by_a_degenerate_fit_is_still_cross_validated(hmri, kvlcc2):
    """The lock-out of issue 33: a fit that puts the longitudinal eta at 0 zeroes the jet swirl's
    gradient, so its score test has no degrees of freedom there. The grower ranks it all the same (locked
    out: testable at the plain model's fit), the round cross-validates it, and the fit is flagged."""
    from rudderjax.calibration import Grower, start_coefficients
    from rudderjax.calibration.growth import _leading

    layout = start_coefficients(kvlcc2, "null", ukc=10.0)
    g = Grower(kvlcc2, hmri, np.ones(len(hmri), bool), layout, torque_model="5.3", smoothness=0.01, folds=3, seed=0, max_iter=20)
    z, loss = g.full(["separate_xy"])
    z = np.array(z)
    z[g.index("longitudinal.eta")] = -800.0  # sigmoid(-800) = 0 exactly: the degenerate point
    g._fits[(frozenset(["separate_xy"]), 1.0)] = (z, loss)
    order, scores = g.ranked(["separate_xy"], ["jet_swirl", "neutral_angle", "straightening_drift"])
    assert scores["jet_swirl"]["df"] == 0 and scores["jet_swirl"].get("locked_out")
    assert "jet_swirl" in order and "straightening_drift" not in order  # no sample has drift: not reachable
    assert "jet_swirl" in _leading(order, scores, confirm_top=1)
    assert "F_X sees no slipstream" in g.unphysical(["separate_xy"])["longitudinal.eta"]
    assert not g.reached[g.index("torque.c_P_alpha")].any() and g.reached[g.index("longitudinal.eta")].all()


def test_every_fit_output_is_accepted_by_the_next_command(kvlcc2_fit, tmp_path):
    """The fitted coefficients.json (with its torque model) loads in predict, forcemap and a ship file."""
    coefficients = kvlcc2_fit / "coefficients.json"
    doc = json.loads(coefficients.read_text())
    assert doc["torque_model"] in ("2.9", "5.3", "5.12", "combined")
    rj.load_coefficients(coefficients)  # every value in range (an eta of 0 was refused here)
    fm = tmp_path / "fm"
    args = ["forcemap", "--ship", "kvlcc2-hmri", "--coefficients", str(coefficients), "--ukc", "10"]
    assert main([*args, "--delta-step", "5", "--eps-step", "30", "--out", str(fm)]) == 0
    toml = (ROOT / "rudderjax" / "data" / "ships" / "kvlcc2-hmri.toml").read_text()
    (tmp_path / "ship.toml").write_text(toml + f'\n[coefficients]\nfile = "{coefficients}"\n')
    ship = rj.load_ship(str(tmp_path / "ship.toml"))
    f = rj.rudder_forces(ship, u=1.17, v=0.0, r=0.0, n=9.9, delta=10.0, ukc=10.0)
    assert np.isfinite(float(f.F_Y)) and float(f.F_Y) > 0


def test_one_propeller_operating_point_holds_w_T_and_says_so(kcs):
    """Every sample at one loading angle: the forces cannot tell w_T from zeta, so w_T is held (at the
    ship's own values without T_P, at the thrust fit's with it: at one loading angle the thrust identifies
    no single knot, so every knot was fitted with the forces and could run to its bound 1) and the grower
    says so; a campaign over many loading angles fits every knot."""
    from rudderjax.calibration import Grower, start_coefficients

    camp = rj.generate_campaign(kcs, size="small", noise=0.01, seed=2, ukc=(1.0,))
    layout = start_coefficients(kcs, "null", ukc=1.0)
    options = dict(torque_model="5.3", smoothness=0.01, folds=2, seed=0, max_iter=10)
    wide = Grower(kcs, camp, np.ones(len(camp), bool), layout, **options)
    assert wide.wake_note == "" and wide.w_T_free.size == np.asarray(layout.w_T.knots).size
    pairs, counts = np.unique(np.stack([camp.u, camp.n]), axis=1, return_counts=True)
    u, n = pairs[:, np.argmax(counts)]
    one = camp.select((camp.u == u) & (camp.n == n))
    assert len(set(one.test_id)) >= 2
    no_thrust = dataclasses.replace(one, T_P=None)
    g = Grower(kcs, no_thrust, np.ones(len(one), bool), layout, **options)
    assert g.w_T_free.size == 0 and "ship's own values" in g.wake_note
    w_T = np.asarray(g.problems[-1].forward(g.z0))[g.index("w_T")]
    knots = np.asarray(layout.w_T.knots)
    np.testing.assert_allclose(w_T, np.asarray(kcs.coefficients.at(1.0).w_T(knots)), atol=1e-9)
    g = Grower(kcs, one, np.ones(len(one), bool), layout, **options)
    assert "thrust fit's values" in g.wake_note and g.w_T_free.size == 0
    w_T = np.asarray(g.problems[-1].forward(g.z0))[g.index("w_T")]
    assert np.all((w_T > -0.5) & (w_T < 0.9)), w_T  # a wake fraction a ship can have, not at the bound 1


def test_no_candidate_with_a_significant_score_is_left_untried(hmri, kvlcc2):
    """The growth on the real runs: at its last round (nothing passed) every candidate with a significant
    score, and every locked-out one, was cross-validated; the final fit has no value a ship cannot have."""
    from rudderjax.calibration import grow, start_coefficients
    from rudderjax.calibration.growth import SIGNIFICANT_SCORE

    layout = start_coefficients(kvlcc2, "null", ukc=10.0)
    g = grow(kvlcc2, hmri, layout, ukc_mask=np.ones(len(hmri), bool), torque_model="combined", max_iter=30)
    last = g.history[-1]
    assert last.added is None
    tried = {c for key in last.tried for c in key}
    due = [c for c, s in last.scores.items() if s.get("locked_out") or (s["df"] > 0 and s["z"] >= SIGNIFICANT_SCORE)]
    assert set(due) <= tried, (due, tried)
    assert g.at_bounds == {}, g.at_bounds


def test_the_growth_adds_a_written_term_and_fits_its_amplitude(kcs):
    """A written term (a drag asymmetric in delta, outside the library) planted in F_X: given to the growth
    as a candidate (``Growth(terms=...)``, the term search's output), it is added, alone, with its
    amplitude, and the held-out F_X is explained."""
    from rudderjax.calibration import Growth, fit_ukc
    from rudderjax.discovery.terms import term_columns
    from rudderjax.written_terms import Term, term_effect

    truth = rj.plain_coefficients(kcs)
    by_ukc = rj.CoefficientsByUKC(ukc=(1.0,), sets=(truth,))
    camp = rj.generate_campaign(kcs, by_ukc, size="small", noise=0.02, seed=4, ukc=(1.0,), torque_model="5.3")
    planted = Term("drag", "delta", "sign", "F_X")
    col, _ = term_columns(kcs, truth, camp, [planted])
    camp = dataclasses.replace(camp, F_X=camp.F_X + 0.3 * col[0])
    res = fit_ukc(kcs, camp, schedule=Growth(terms=(planted,)), torque_model="5.3", heldout=rj.heldout_mask(camp, 0.2, 0))
    assert res.model.effects == [term_effect(planted)], res.model.effects
    assert float(res.coefficients.terms.amplitude(planted.name)) == pytest.approx(0.3, rel=0.05)
    assert res.stats_heldout["F_X"]["cod"] > 0.99
