"""Calibration on real data: the KVLCC2 example (HMRI, SIMMAN 2014), any depth, the jet-swirl term,
missing components, the model-growth default, ``predict`` and bad settings."""

import importlib.util
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.app.cli import main
from rudderjax.calibration import fold_ids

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
    assert hmri.F_Y[i] == pytest.approx(1.1082e-3 * q, rel=1e-9) and hmri.T_P[i] == pytest.approx(1.2349e-3 * q, rel=1e-9)
    assert 35 < hmri.F_Y[i] < 36 and 39 < hmri.T_P[i] < 40  # newtons, the plausibility PROVENANCE.md cites
    assert len(hmri) == 29 and np.all(np.isnan(hmri.F_Q)) and np.all(hmri.ukc == 10.0)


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
    """The default (growth) on the 29 real runs: F_X at delta = 0 is forward; only the jet swirl can make
    it, and the chosen model has it; cross-validated R^2 F_Y >= 0.95 and F_X >= 0.90 with < 10 values."""
    doc = json.loads((kvlcc2_fit / "report.json").read_text())
    model = doc["fit"]["ukc"]["10.0"]["model"]
    assert "jet_swirl" in model["effects"], model
    assert model["cv_r2"]["F_Y"] >= 0.95 and model["cv_r2"]["F_X"] >= 0.90, model["cv_r2"]
    assert model["cv_base"]["r2"]["F_X"] < 0.5  # the plain model cannot
    assert model["fitted_values"] < 10
    assert doc["components"]["F_Q"] == {"measured": False, "n": 0}  # marked, never NaN
    assert "NaN" not in (kvlcc2_fit / "report.json").read_text()
    md = (kvlcc2_fit / "report.md").read_text()
    assert "not measured" in md and "jet_swirl" in md


def test_predict_checks_a_fit_on_a_campaign(kvlcc2_fit, tmp_path, hmri):
    out = tmp_path / "p"
    coefficients = str(kvlcc2_fit / "coefficients.json")
    assert main(["predict", EXAMPLE, "--ship", "kvlcc2-hmri", "--coefficients", coefficients, "--out", str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert doc["components"]["F_Q"] == {"measured": False, "n": 0}
    assert doc["components"]["F_Y"]["r2"] > 0.97 and doc["components"]["F_Y"]["n"] == 29
    lines = (out / "prediction.csv").read_text().splitlines()
    assert len(lines) == 30 and lines[0].endswith("F_X_model,F_Y_model,F_Q_model")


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
