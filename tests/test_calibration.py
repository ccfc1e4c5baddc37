"""Calibration: the thrust identity for w_T, recovery of the true coefficients within their standard
errors, held-out statistics, the local-minimum check, Huber against outliers, unmeasured components,
the report and the command line."""

import dataclasses
import json

import numpy as np
import pytest

import rudderjax as rj
from rudderjax import calibration as cal
from rudderjax import load_coefficients
from rudderjax.app.cli import main
from rudderjax.app.fit_report import write_fit_report
from rudderjax.calibration import Staged, fit_campaign, fit_ukc, heldout_mask, regression_stats, wake_from_thrust
from rudderjax.calibration.probes import hat_weights
from rudderjax.calibration.solver import damped_step, gram, select_columns
from rudderjax.parameters import parameters, relayout
from rudderjax.synthetic import generate_campaign


def _forward_shift_kcs():
    """The KCS with the torque defaults of 0.1.0 ("forward-shift"): the truth these recovery tests were
    measured on. With the "fig19b" defaults the graduated schedule's null start ends in a worse local
    minimum on this campaign (loss 1.04 against 0.40 from the truth, measured 2026-12-15), which the
    second start reports (test_a_second_start_that_stops_short_is_flagged)."""
    import equinox as eqx

    kcs = rj.load_ship("kcs")
    c = rj.default_coefficients(D_P=float(kcs.propeller.D_P), height=float(kcs.rudder.height), torque="forward-shift")
    return eqx.tree_at(lambda s: s.coefficients, kcs, c)


@pytest.fixture(scope="module")
def small_1():
    """Small campaign at ukc 1.0, 2 % noise (the recovery case)."""
    return generate_campaign(_forward_shift_kcs(), size="small", noise=0.02, seed=1, ukc=(1.0,))


@pytest.fixture(scope="module")
def recovery(small_1):
    held = heldout_mask(small_1, 0.2)
    return fit_ukc(_forward_shift_kcs(), small_1, heldout=held, schedule=Staged("graduated", start="null"))


def test_regression_stats_are_the_papers_trend_line():
    x = np.linspace(-2, 3, 50)
    s = regression_stats(0.9 * x + 0.1, x)
    assert s["slope"] == pytest.approx(0.9) and s["intercept"] == pytest.approx(0.1) and s["trend_r2"] == pytest.approx(1.0)
    assert s["rmse"] == pytest.approx(np.sqrt(np.mean((0.1 - 0.1 * x) ** 2)))
    assert s["cod"] == pytest.approx(1 - np.sum((0.1 - 0.1 * x) ** 2) / np.sum((x - x.mean()) ** 2))


def test_a_wrong_amplitude_has_a_perfect_trend_line_and_a_negative_coefficient_of_determination():
    """The case that misled: a prediction 2.6 times the measurement. The trend line's R^2 is 1 (it fits
    any slope); 1 - SSE/SST is 1 - 1.6^2 (worse than the mean); the nrms is 1.6."""
    x = np.random.default_rng(0).normal(0.0, 1.0, 200)
    x -= x.mean()
    s = regression_stats(2.6 * x, x)
    assert s["trend_r2"] == pytest.approx(1.0) and s["slope"] == pytest.approx(2.6)
    assert s["cod"] == pytest.approx(1 - 1.6**2) and s["nrmse"] == pytest.approx(1.6)


def test_the_campaigns_own_noise_is_recovered_from_neighbouring_samples(kcs):
    """noise_sd on a campaign with known Gaussian noise: within 30 % of it (an upper bound: the sweeps'
    curvature), and 0 triples (NaN) for a campaign of single samples that share no sweep."""
    from rudderjax.calibration.statistics import noise_sd

    clean = generate_campaign(kcs, size="small", noise=0.0, seed=3, ukc=(1.0,))
    rng = np.random.default_rng(5)
    sd = 0.05 * np.std(clean.F_Y)
    noisy = dataclasses.replace(clean, F_Y=clean.F_Y + rng.normal(0.0, sd, len(clean)))
    est, triples = noise_sd(noisy, "F_Y")
    assert triples > 100 and 0.9 * sd < est < 1.3 * sd, (est, sd)
    lone = clean.select(np.r_[True, np.zeros(len(clean) - 1, bool)])
    assert noise_sd(lone, "F_Y")[1] == 0 and np.isnan(noise_sd(lone, "F_Y")[0])


def test_heldout_split_is_by_test_and_seeded(kcs):
    c = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,))
    m = heldout_mask(c, 0.25, seed=4)
    assert 0.1 < m.mean() < 0.4
    for tid in np.unique(c.test_id):
        assert len(set(m[c.test_id == tid])) == 1  # whole tests, never split
    np.testing.assert_array_equal(m, heldout_mask(c, 0.25, seed=4))


def test_wake_from_thrust_recovers_w_T_exactly_without_noise(kcs):
    camp = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,))
    layout = cal.start_coefficients(kcs, "null").w_T
    table, info = wake_from_thrust(kcs, camp, layout)
    truth = kcs.coefficients[1.0].w_T
    # per sample: (4.1) solved for eps gives the true w_T(eps*)
    np.testing.assert_allclose(info["w_T"], np.asarray(truth(info["eps_star"])), atol=1e-4)
    # the table at the knots the thrust identifies
    ok = info["identified"]
    assert ok.sum() >= 5
    np.testing.assert_allclose(np.asarray(table.values)[ok], np.asarray(truth(np.asarray(table.knots)))[ok], atol=2e-3)
    # every left-out sample is counted with its reason
    n0 = int(np.sum(camp.n == 0))
    assert info["excluded"]["n = 0 (no loading angle to solve for)"] == n0
    assert info["used"] + sum(info["excluded"].values()) == len(camp)


def test_wake_from_thrust_is_unbiased_at_the_knots_it_holds(kcs):
    """With 3 % noise on a paper-size programme every knot the thrust identifies (and the force fit then
    holds) lies within 3 standard errors of the truth. The per-sample inversion's fit alone was 7.6-8.7
    SE off at the 165 deg knot (noise seeds 1-3), where dT/dw_T is small: the Gauss-Newton fit to the
    thrust itself removes that bias."""
    camp = generate_campaign(kcs, size="paper", noise=0.03, seed=2, ukc=(1.0,))
    layout = cal.start_coefficients(kcs, "null", knot_step_deg=15.0).w_T
    table, info = wake_from_thrust(kcs, camp, layout)
    ok = info["identified"]
    assert ok.sum() >= 8
    truth = np.asarray(kcs.coefficients[1.0].w_T(np.asarray(table.knots)))
    z = (np.asarray(table.values) - truth) / info["stderr"]
    assert np.all(np.abs(z[ok]) < 3.0), np.round(z[ok], 1)
    assert info["used"] + sum(info["excluded"].values()) == len(camp)
    assert np.isfinite(info["residual"]).all() and info["residual"].size == info["used"]


def test_recovery_within_standard_errors_and_heldout_r2(recovery):
    """2 % noise, start from the plain model: every identifiable value within 3 standard errors of the
    truth (and most within 2), held-out R^2 >= 0.99 (F_X, F_Y) and >= 0.97 (F_Q)."""
    res = recovery
    truth = np.asarray(parameters(relayout(res.coefficients, _forward_shift_kcs().coefficients[1.0]))[0])
    ok = res.identifiable
    assert ok.sum() >= 40
    z = (res.theta[ok] - truth[ok]) / res.stderr[ok]
    assert np.all(np.abs(z) < 3.0), sorted(zip(np.abs(z), np.asarray(res.names)[ok]))[-5:]
    assert np.mean(np.abs(z) < 2.0) >= 0.9
    h = res.stats_heldout
    assert h["F_X"]["cod"] >= 0.99 and h["F_Y"]["cod"] >= 0.99 and h["F_Q"]["cod"] >= 0.97, h
    for k in ("F_X", "F_Y", "F_Q"):
        assert abs(h[k]["slope"] - 1) < 0.05
    # the non-identifiable ones carry a reason
    assert set(res.reasons) == {n for n, i in zip(res.names, ok) if not i}
    assert any("not used by torque model 5.3" in v for v in res.reasons.values())


def test_recovery_from_the_gauges_axes():
    """The recovery campaign measured by a gauge in rudder-fixed axes (F_T, F_N, the 2 % noise the gauge's,
    in that frame): the fit compares the model in that frame and recovers the truth as well: every
    identifiable value within 3 standard errors, held-out 1 - SSE/SST >= 0.99 for F_T, F_N and >= 0.97 for F_Q."""
    from rudderjax.campaign import reframed

    clean = generate_campaign(_forward_shift_kcs(), size="small", noise=0.0, seed=1, ukc=(1.0,))
    turned = reframed(clean, "rudder")
    rng = np.random.default_rng(1)
    noisy = {
        k: getattr(turned, k) + rng.normal(0.0, 0.02 * np.sqrt(np.mean(getattr(turned, k) ** 2)), len(turned))
        for k in ("F_T", "F_N", "F_Q")
    }
    turned = dataclasses.replace(turned, **noisy)
    held = heldout_mask(turned, 0.2)
    res = fit_ukc(_forward_shift_kcs(), turned, heldout=held, schedule=Staged("graduated", start="null"))
    truth = np.asarray(parameters(relayout(res.coefficients, _forward_shift_kcs().coefficients[1.0]))[0])
    ok = res.identifiable
    assert ok.sum() >= 40
    z = (res.theta[ok] - truth[ok]) / res.stderr[ok]
    assert np.all(np.abs(z) < 3.0), sorted(zip(np.abs(z), np.asarray(res.names)[ok]))[-5:]
    h = res.stats_heldout
    assert set(h) == {"F_T", "F_N", "F_Q"}
    assert h["F_T"]["cod"] >= 0.99 and h["F_N"]["cod"] >= 0.99 and h["F_Q"]["cod"] >= 0.97, h


def test_a_poor_start_is_fitted_and_reported_beside_the_truths(recovery):
    """The graduated schedule from the plain model and from the truth: both reported, the lower kept,
    ``same_loss`` says whether they agree. On the small KCS campaigns of noise seeds 1-3 the null start
    stops in a worse minimum of the stiff first stage (loss 2.6-2.75 against 0.53-0.55; measured
    2026-12-22, docs/guides/calibration.md); seed 1 reached the truth's loss before w_T was fitted to
    the thrust itself, by chance. The default schedule (growth) does not start this way."""
    losses = {s["start"]: s["loss"] for s in recovery.starts}
    assert set(losses) == {"null", "ship coefficients"}
    assert recovery.loss == min(losses.values()) == losses["ship coefficients"]
    lo, hi = sorted(losses.values())
    assert recovery.same_loss == (hi - lo <= 1e-3 * lo)


def test_a_second_start_that_stops_short_is_flagged(kcs, small_1, tmp_path):
    """Two starts that end at different losses (here the null start given two iterations per stage
    against the ship's set): same_loss is False, the lower loss is kept, and the report says so."""
    held = heldout_mask(small_1, 0.2)
    res = fit_ukc(kcs, small_1, heldout=held, schedule=Staged("joint", second_start="null"), max_iter=2)
    losses = [s["loss"] for s in res.starts]
    assert [s["start"] for s in res.starts] == ["ship coefficients", "second start"]
    assert res.loss == min(losses) == losses[0]
    assert not res.same_loss and losses[1] > 1.5 * losses[0], losses
    fit = cal.CampaignFit(
        coefficients=rj.CoefficientsByUKC(ukc=(1.0,), sets=(res.coefficients,)),
        per_ukc={1.0: res},
        stats_fit={},
        stats_heldout={},
        n_samples=len(small_1),
        torque_model="5.3",
        seconds=res.seconds,
        schedule="joint",
    )
    write_fit_report(fit, small_1, kcs, tmp_path)
    doc = json.loads((tmp_path / "report.json").read_text())
    assert doc["fit"]["ukc"]["1.0"]["same_loss"] is False
    assert "did NOT reach the same loss" in (tmp_path / "report.md").read_text()


def test_huber_resists_outliers(kcs):
    camp = generate_campaign(kcs, size="small", noise=0.01, seed=5, ukc=(1.0,))
    rng = np.random.default_rng(0)
    bad = rng.choice(len(camp), size=len(camp) // 25, replace=False)
    F_Y = camp.F_Y.copy()
    F_Y[bad] += 0.5 * np.std(F_Y) * rng.choice([-1, 1], bad.size)
    dirty = dataclasses.replace(camp, F_Y=F_Y)
    truth = np.asarray(parameters(cal.start_coefficients(kcs, None))[0])
    err = {}
    for huber in (None, 0.05):
        res = fit_ukc(kcs, dirty, schedule=Staged("joint", second_start=False, huber=huber))
        ok = res.identifiable & np.array([n.startswith("lateral.") for n in res.names])
        err[huber] = np.sqrt(np.mean((res.theta[ok] - truth[ok]) ** 2))
    assert err[0.05] < 0.5 * err[None], err


def test_unmeasured_torque_is_left_out_and_counted(kcs):
    camp = generate_campaign(kcs, size="small", noise=0.02, seed=2, ukc=(1.0,))
    F_Q = camp.F_Q.copy()
    gone = np.char.find(camp.test_id.astype(str), "drift") >= 0
    F_Q[gone] = np.nan
    res = fit_ukc(kcs, dataclasses.replace(camp, F_Q=F_Q), schedule=Staged("joint", second_start=False), max_iter=15)
    assert res.counts["F_Q"]["not_measured"] == int(gone.sum())
    assert res.counts["F_X"]["not_measured"] == 0
    assert res.stats_fit["F_Q"]["n"] == int((~gone).sum())
    assert np.isfinite(res.loss)


def test_fit_command_writes_report_and_a_coefficient_file_forcemap_accepts(kcs, tmp_path, capsys):
    camp_file = tmp_path / "c.csv"
    args = ["campaign", "--ship", "kcs", "--size", "small", "--ukc", "1.0", "0.2", "--seed", "3", "--out", str(camp_file)]
    assert main(args) == 0
    out = tmp_path / "fit"
    assert main(["fit", str(camp_file), "--ship", "kcs", "--out", str(out), "--no-second-start", "--schedule", "joint"]) == 0
    for f in ("coefficients.json", "report.json", "report.md", "scatter.png", "tables.png", "residuals.png"):
        assert (out / f).is_file(), f
    doc = json.loads((out / "report.json").read_text())
    assert doc["n_samples"] == 760 and doc["coefficients"] == "coefficients.json"
    for part in ("components", "heldout"):
        assert set(doc[part]) == {"F_X", "F_Y", "F_Q"}
        for s in doc[part].values():
            assert {"cod", "nrmse", "slope", "intercept", "trend_r2", "rmse"} <= set(s)
    assert set(doc["per_ukc"]) == {"1.0", "0.2"} and set(doc["per_ukc"]["0.2"]) == {"F_X", "F_Y", "F_Q"}
    assert doc["components"]["F_Y"]["cod"] > 0.99
    coeffs = load_coefficients(out / "coefficients.json")
    assert set(coeffs.ukc) == {1.0, 0.2}
    assert (
        main(
            [
                "forcemap",
                "--ship",
                "kcs",
                "--coefficients",
                str(out / "coefficients.json"),
                "--ukc",
                "0.2",
                "--eps-step",
                "30",
                "--delta-step",
                "35",
                "--out",
                str(tmp_path / "fm"),
            ]
        )
        == 0
    )
    assert (tmp_path / "fm" / "forcemap.nc").is_file()
    # and predict takes it on the campaign it came from (every output accepted by the next command)
    pred = tmp_path / "pred"
    assert (
        main(["predict", str(camp_file), "--ship", "kcs", "--coefficients", str(out / "coefficients.json"), "--out", str(pred)])
        == 0
    )
    assert json.loads((pred / "report.json").read_text())["components"]["F_Y"]["cod"] > 0.99


def test_fit_campaign_pools_the_ukc_sets(kcs, tmp_path):
    camp = generate_campaign(kcs, size="small", noise=0.02, seed=3, ukc=(0.5, 0.1))
    messages = []
    fit = fit_campaign(kcs, camp, schedule=Staged("joint", second_start=False), max_iter=20, progress=messages.append)
    assert fit.coefficients.ukc == (0.5, 0.1) and len(messages) == 2
    n_fit = sum(r.stats_fit["F_Y"]["n"] for r in fit.per_ukc.values())
    assert fit.stats_fit["F_Y"]["n"] == n_fit
    files = write_fit_report(fit, camp, kcs, tmp_path / "r", truth=kcs.coefficients)
    assert all(f.is_file() for f in files)


@pytest.mark.parametrize(
    "torque_model, huber, frames",
    [
        ("5.3", None, "ship"),
        ("5.12", 0.05, "ship"),
        ("combined", None, "both"),
        ("2.9", 0.05, "ship"),
        ("5.3", 0.05, "both"),
        ("5.3", None, "terms"),
    ],
)
def test_probe_jacobian_equals_the_dense_one(kcs, small_1, torque_model, huber, frames):
    """The sparse Jacobian the fit uses (looked-up-value probes, hat weights) equals jax.jacfwd,
    padded rows, columns left out, prior rows and c_P(alpha) (looked up at a parameter-dependent angle)
    included, and with some tests measured in rudder axes (a turned pair: both rows reached by either set)."""
    import jax.numpy as jnp

    from rudderjax.campaign import reframed

    if frames in ("both", "terms"):
        tests = np.unique(small_1.test_id)
        small_1 = reframed(small_1, "rudder", np.isin(small_1.test_id, tests[::2]))
        assert set(small_1.frame) == {"ship", "rudder"}
    c = cal.start_coefficients(kcs, None)
    if frames == "terms":  # written terms on a ship-axis, a rudder-axis component and the torque
        from rudderjax.written_terms import Term, with_terms

        terms = [
            Term("drag", "delta", "sign", "F_X"),
            Term("lift", "alpha", "cos", "F_T"),
            Term("q_torque", "eps_star", "sin", "F_Q"),
        ]
        c = with_terms(c, terms, [0.2, -0.3, 0.01])
    prob = cal.Problem(kcs, c, torque_model=torque_model, smoothness=0.01, huber=huber)
    pts, meas, w, sub = cal.campaign_arrays(small_1, np.ones(len(small_1), bool), len(small_1) + 7)
    assert pts.shape[0] == (5 if frames == "ship" else 6)
    scale = cal.component_scales(sub)
    args = tuple(jnp.asarray(a) for a in (pts, meas, w, scale, 3.0))
    z = prob.inverse(np.asarray(parameters(c)[0])) + 0.1 * np.random.default_rng(0).standard_normal(len(prob.names))
    columns = np.ones(len(prob.names), bool)
    columns[::7] = False  # some knots of a table held
    wi = prob.index("w_T")[[3, 7, 8, 15]]  # prior rows on w_T knots (the thrust's information), one held
    U = np.triu(np.random.default_rng(1).uniform(0.5, 2.0, (4, 4)))
    prob = cal.Problem(kcs, c, torque_model=torque_model, smoothness=0.01, huber=huber, prior=(wi, U, prob.forward(z)[wi] + 0.01))
    prob.set_pattern(pts, columns)
    # far fewer forward passes than parameters (the suction loss: one more); with written terms the two
    # inflow sets no longer share passes (a term reads both on any row), and each term has its own
    bound = 14 if c.terms is None else 24
    assert prob.pattern.n_passes <= bound < len(prob.names) / 10
    dense = np.asarray(prob.jacobian_dense(jnp.asarray(z), *args)) * columns[None, :]
    assert np.all(np.isfinite(dense)) and np.abs(dense[:, prob.index.matches(["torque.c_P_alpha"])]).max() > 0
    J = prob.jacobian_sparse(z, *args)
    np.testing.assert_allclose(J.toarray(), dense, rtol=0, atol=1e-12 * np.abs(dense).max())
    # its normal equations (the sparse product, exact zeros dropped) are J^T J
    cols = np.flatnonzero(columns)
    assert (select_columns(J, cols) != J[:, cols]).nnz == 0  # the copy-free column selection
    H = dense[:, cols].T @ dense[:, cols]
    np.testing.assert_allclose(gram(J[:, cols]), H, rtol=0, atol=1e-12 * np.abs(H).max())


def test_hat_weights_interpolate_a_periodic_table():
    """The weights of the probes reproduce the table's own lookup, across the wrap and at the knots."""
    from rudderjax.tables import Table

    rng = np.random.default_rng(3)
    for m in (1, 2, 5, 24):
        knots = np.sort(rng.uniform(-np.pi, np.pi, m))
        values = rng.standard_normal(m)
        x = np.concatenate([rng.uniform(-4 * np.pi, 4 * np.pi, 200), knots, knots + 2 * np.pi])
        j, w = hat_weights(knots, x)
        np.testing.assert_allclose((w * values[j]).sum(axis=0), np.asarray(Table(knots, values)(x)), atol=1e-12)
        np.testing.assert_allclose(w.sum(axis=0), 1.0)


def test_torque_tables_used_match_the_model(kcs):
    """A torque table is 'used' exactly when F_Q depends on it in that torque model."""
    import jax

    c = kcs.coefficients[1.0]
    pts = (np.array([0.5, -0.3, 0.4]), np.array([0.05, -0.02, 0.0]), np.array([0.01, 0.0, -0.02]), np.array([5.0, 4.0, -3.0]))
    delta = np.deg2rad(np.array([10.0, -20.0, 5.0]))
    for model in ("2.9", "5.3", "5.12", "combined"):
        g = jax.grad(lambda cc, m=model: rj.evaluate(kcs, cc, *pts, delta, torque_model=m).F_Q.sum())(c)
        used = {
            f"torque.{f}"
            for f in ("c_P_eps", "c_P_alpha", "F_Q_beta", "F_Q_gamma", "F_Q_eps")
            if np.any(np.asarray(getattr(g.torque, f).values) != 0)
        }
        assert used == set(cal.torque_tables_used(model)), model


def test_stratified_split_keeps_every_test_type_in_both_splits(kcs):
    c = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,))
    m = heldout_mask(c, 0.2, seed=3, by_type=True)
    for t in set(c.test_type.tolist()):
        tests = set(c.test_id[c.test_type == t].tolist())
        held = set(c.test_id[(c.test_type == t) & m].tolist())
        assert 1 <= len(held) < len(tests), t  # at least one held out, at least one fitted
    for tid in np.unique(c.test_id):
        assert len(set(m[c.test_id == tid])) == 1
    one = c.select(c.test_id == c.test_id[0])  # a single test is never held out
    assert not heldout_mask(one, 0.5, by_type=True).any()


def test_damped_step_solves_the_damped_normal_equations():
    """The LM step -(H + lam diag(d))^-1 g: Cholesky on a positive definite matrix (H left
    unchanged), LU where it is not."""
    rng = np.random.default_rng(5)
    J = rng.standard_normal((60, 20))
    H, g, d = J.T @ J, rng.standard_normal(20), rng.uniform(0.5, 2.0, 20)
    H0 = H.copy()
    for lam in (1e-6, 1e-2, 10.0):
        np.testing.assert_allclose(damped_step(H, g, lam, d), -np.linalg.solve(H + lam * np.diag(d), g), rtol=1e-9)
    np.testing.assert_array_equal(H, H0)
    indefinite = H - 1.5 * np.abs(np.linalg.eigvalsh(H)).max() * np.eye(20) * (np.arange(20) == 3)
    step = damped_step(indefinite, g, 1e-3, d)
    np.testing.assert_allclose(step, -np.linalg.solve(indefinite + 1e-3 * np.diag(d), g), rtol=1e-9)


def test_problems_of_the_same_structure_share_one_compilation_and_see_their_own_values(kcs, small_1):
    """The residuals are compiled once per structure (JAX's own cache): a second problem with other
    start values, or a ship with another value, compiles nothing new, and each sees its own values."""
    import equinox as eqx
    import jax.numpy as jnp

    from rudderjax.calibration import residuals as compiled

    c = cal.start_coefficients(kcs, None)
    pts, meas, w, sub = cal.campaign_arrays(small_1, np.ones(len(small_1), bool), cal.bucket(len(small_1)))
    args = tuple(jnp.asarray(a) for a in (pts, meas, w, cal.component_scales(sub), 1.0))
    a = cal.Problem(kcs, c, torque_model="5.3", smoothness=0.01, huber=None)
    z = a.inverse(np.asarray(parameters(c)[0]))
    r_a = np.asarray(a.residuals(z, *args))
    size = compiled.residuals._cache_size()
    other_ship = eqx.tree_at(lambda s: s.rho, kcs, kcs.rho * 1.01)
    b = cal.Problem(other_ship, cal.start_coefficients(kcs, "null"), torque_model="5.3", smoothness=0.01, huber=None)
    r_b = np.asarray(b.residuals(z, *args))
    assert compiled.residuals._cache_size() == size
    rows = 3 * pts.shape[1]
    np.testing.assert_allclose(
        r_b[:rows] + meas.ravel() / np.repeat(args[3], pts.shape[1]) * w.ravel(),
        1.01 * (r_a[:rows] + meas.ravel() / np.repeat(args[3], pts.shape[1]) * w.ravel()),
        rtol=1e-12,
        atol=1e-12,
    )  # fmt: skip  (forces scale with rho)
    huber = cal.Problem(kcs, c, torque_model="5.3", smoothness=0.01, huber=0.05)
    assert not np.allclose(np.asarray(huber.residuals(z, *args)), r_a)


def test_the_thrust_knots_are_fitted_with_the_thrust_as_prior_rows(kcs, small_1):
    """The w_T knots the thrust informs (every one it identifies, and those it knows less well) are not
    held: their prior rows carry the thrust's information (U^T U = its Gauss-Newton matrix there), and the
    fit moves them from the thrust's values by no more than a few of the thrust's standard errors."""
    from rudderjax.calibration.wake import informed, thrust_prior

    layout = cal.start_coefficients(kcs, "null")
    table, info = cal.wake_from_thrust(kcs, small_1, layout.w_T)
    ok = informed(info)
    assert info["identified"].sum() >= 2 and np.all(ok[info["identified"]]) and ok.sum() > info["identified"].sum()
    idx, U, mu = thrust_prior(table, info, np.arange(ok.size))
    np.testing.assert_allclose(U.T @ U, info["information"][np.ix_(ok, ok)], rtol=1e-9, atol=1e-9 * np.abs(U.T @ U).max())
    assert np.array_equal(idx, np.flatnonzero(ok)) and np.array_equal(mu, np.asarray(table.values)[ok])
    res = rj.fit_ukc(kcs, small_1, ukc=1.0, schedule=Staged("graduated", start="null", second_start=False), max_iter=30)
    wT = res.theta[res.index("w_T")][ok]
    assert np.any(wT != mu)  # fitted, not held
    assert np.all(np.abs(wT - mu) < 5 * info["stderr"][ok])
    assert np.all(np.isfinite(res.stderr[res.index("w_T")][ok]))


def test_a_schedule_is_an_object_and_an_option_that_does_not_apply_cannot_be_passed(kcs, small_1):
    """Growth() takes no start, Huber loss or wake; Staged checks its stage list, wake and start; a
    schedule named by a string is refused (it would be a switch that silently ignores options)."""
    with pytest.raises(TypeError):
        cal.Growth(start="null")
    with pytest.raises(ValueError, match="Staged schedule must be one of"):
        Staged("growth")
    with pytest.raises(ValueError, match="wake must be one of"):
        Staged("graduated", wake="thrusts")
    with pytest.raises(ValueError, match="start must be None, 'null' or a coefficient set"):
        Staged("joint", start="ship")
    with pytest.raises(TypeError, match=r"schedule must be Growth\(\) or Staged"):
        fit_ukc(kcs, small_1, schedule="graduated")
