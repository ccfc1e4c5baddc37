"""Captive-test planning: the programme's tests, the information blocks, the designs and the plan file."""

from __future__ import annotations

import dataclasses
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rudderjax.io import InputError
from rudderjax.planning import (
    Ds,
    Information,
    candidate_information,
    criterion_named,
    evaluate_design,
    read_plan,
    relaxed,
    select_tests,
    write_plan,
)
from rudderjax.planning.design import _gain_one, _gains, _Groups, stratified_design
from rudderjax.programme import CaptiveTest, programme, run_samples
from rudderjax.synthetic import generate_campaign

jax.config.update("jax_enable_x64", True)


# ---------------------------------------------------------------- the programme and the plan file


def test_the_programmes_have_the_papers_sizes():
    assert len(programme("paper")) == 418  # sec. 3: more than 400 captive tests per water depth
    assert len(programme("small")) == 30
    assert 1800 <= len(programme("dense")) <= 2200
    for size in ("paper", "small", "dense"):
        kinds = {t.test_type for t in programme(size)}
        assert kinds == {"bollard", "straight", "drift", "yaw", "drift_yaw", "rudder_sweep"}


def test_a_test_needs_its_familys_parameters_and_no_others():
    with pytest.raises(ValueError, match="needs n_ratio"):
        CaptiveTest("bollard")
    with pytest.raises(ValueError, match="has no delta_deg"):
        CaptiveTest("bollard", n_ratio=1.0, delta_deg=5.0)
    with pytest.raises(ValueError, match="whole number"):
        CaptiveTest("straight", speed_ratio=1.0, n_ratio=1.0, samples=2.5)
    with pytest.raises(ValueError, match="unknown test_type"):
        CaptiveTest("zigzag")


def test_drift_samples_keep_the_speed_and_cover_the_drift_angles(kcs):
    t = CaptiveTest("drift", speed_ratio=0.7, n_ratio=1.0, delta_deg=10.0, samples=36)
    s = run_samples(t, u_ref=float(kcs.u_ref), n_ref=float(kcs.n_ref), L_pp=float(kcs.L_pp))
    np.testing.assert_allclose(np.hypot(s["u"], s["v"]), 0.7 * float(kcs.u_ref), rtol=1e-12)
    beta = np.rad2deg(np.arctan2(-s["v"], s["u"]))
    np.testing.assert_allclose(np.sort(np.mod(beta + 180, 360) - 180), np.arange(-180.0, 180.0, 10.0), atol=1e-9)
    assert np.all(s["delta"] == 10.0) and np.all(s["n"] == float(kcs.n_ref))


def test_a_plan_file_round_trips_and_runs_as_a_campaign(kcs, tmp_path):
    plan = {1.0: programme("small")[:5] + programme("small")[:1], 0.5: programme("small")[10:12]}  # a repeat too
    write_plan(tmp_path / "plan.csv", plan)
    back = read_plan(tmp_path / "plan.csv")
    assert back == plan
    c = generate_campaign(kcs, ukc=(1.0,), tests=back[1.0], noise_newtons=(0.0, 0.0, 0.0, 0.0))
    assert len(set(c.test_id.tolist())) == 6  # the repeated test is a run of its own
    ref = generate_campaign(kcs, ukc=(1.0,), size="small", noise=0.0)
    first = ref.test_id == ref.test_id[0]
    np.testing.assert_allclose(c.F_Y[c.test_id == c.test_id[0]], ref.F_Y[first], rtol=1e-12)  # the same test, the same forces


def test_noise_in_newtons_is_the_same_whatever_the_tests(kcs):
    sd = (0.02, 0.05, 0.001, 0.1)
    a = generate_campaign(kcs, ukc=(1.0,), tests=programme("small")[:4], noise_newtons=sd, seed=3)
    clean = generate_campaign(kcs, ukc=(1.0,), tests=programme("small")[:4], noise=0.0, seed=3)
    big = generate_campaign(kcs, ukc=(1.0,), tests=programme("small")[:4], noise=0.02, seed=3)
    np.testing.assert_allclose(
        a.F_X - clean.F_X, (big.F_X - clean.F_X) * 0.02 / (0.02 * np.sqrt(np.mean(clean.F_X**2))), rtol=1e-9
    )
    with pytest.raises(ValueError, match="four finite numbers"):
        generate_campaign(kcs, ukc=(1.0,), tests=programme("small")[:4], noise_newtons=(0.1, 0.1, 0.1))


def test_the_verifications_programmes_share_the_noise_of_their_common_tests(kcs, tmp_path):
    from rudderjax.app import plan_verification as verify

    pool = programme("small")
    extra = CaptiveTest("straight", speed_ratio=0.55, n_ratio=1.0, samples=5)  # not in the pool
    write_plan(tmp_path / "plan.csv", {1.0: [pool[3], pool[7], pool[3], extra]})  # pool[3] run twice
    spec = verify.verification_tasks(ship="kcs", plan=tmp_path / "plan.csv", ukc=1.0, seeds=1, randoms=1, pool="small")
    by = {s["programme"]: s for s in spec}
    ship, c0, noise = verify._setup(by["full"])
    truth = verify._truth(by["full"], c0)
    full, n_full, _ = verify._campaign(by["full"], ship, truth, noise)
    plan, n_plan, same = verify._campaign(by["plan"], ship, truth, noise)
    assert (n_full, n_plan) == (30, 4)
    np.testing.assert_array_equal(same.F_Y, full.F_Y)  # every programme of a seed gets the same full campaign
    for tid in set(plan.test_id.tolist()):
        if tid.startswith("extra-"):
            continue
        np.testing.assert_array_equal(plan.F_Y[plan.test_id == tid], full.F_Y[full.test_id == tid])  # the same run
    assert len(set(plan.test_id.tolist())) == 4
    first, second = f"ukc100-{pool[3].test_type}-0003", f"extra-ukc100-{pool[3].test_type}-0000"
    a, b = full.select(full.test_id == first), plan.select(plan.test_id == second)
    np.testing.assert_array_equal(b.delta, a.delta)  # the second run of the same test ...
    assert np.all(b.F_Y != a.F_Y)  # ... with noise of its own
    rnd, n_rnd, _ = verify._campaign(by["random-0"], ship, truth, noise)
    assert n_rnd == 4 and np.isin(rnd.test_id, full.test_id).all()


def test_a_second_plan_reuses_the_fits_that_do_not_depend_on_the_plan(tmp_path, monkeypatch, capsys):
    """``plan verify --reuse DIR``: the full programme's fits, and the random and stratified programmes' of the
    same size, come from another verification's run log; only what depends on the plan is fitted."""
    import json

    from rudderjax.app import plan_verify
    from rudderjax.app.cli import main

    monkeypatch.setenv("RUDDERJAX_NO_CACHE", "1")
    fitted, target = [], []

    def identifiable(info):  # the first value only; the stand-in fits report it
        target[:] = [info.names[0]]
        return [True] + [False] * (len(info.names) - 1)

    def fake_fit(spec):  # a stand-in for the growth fit: its record says which spec it fitted
        fitted.append((spec["plan"], spec["seed"], spec["programme"]))
        return {
            "tests": 2 if spec["programme"] != "full" else 30,
            "names": target,
            "error": [0.1 * (1 + spec["seed"])],
            "stderr": [0.1],
            "identifiable": [True],
            "heldout_rms": [1.0, 1.0, 1.0],
            "fit_seconds": 0.0,
        }

    monkeypatch.setattr(plan_verify, "_run", fake_fit)
    monkeypatch.setattr("rudderjax.planning.criteria.reference_identifiable", identifiable)
    names = types.SimpleNamespace(names=["lateral.K_m@+0deg", "lateral.zeta@+0deg"])  # the information's names only
    monkeypatch.setattr("rudderjax.planning.information.candidate_information", lambda *a, **k: names)
    pool = programme("small")
    for name, tests in (("a", [pool[1], pool[2]]), ("b", [pool[3], pool[3]]), ("c", [pool[4]])):
        write_plan(tmp_path / f"{name}.csv", {1.0: tests})
    common = ["plan", "verify", "--pool", "small", "--seeds", "2", "--randoms", "1", "--workers", "0"]
    assert main([*common, "--plan", str(tmp_path / "a.csv"), "--out", str(tmp_path / "va")]) == 0
    assert len(fitted) == 8  # 2 seeds x (full, plan, stratified, random-0)
    fitted.clear()
    assert main([*common, "--plan", str(tmp_path / "b.csv"), "--reuse", str(tmp_path / "va"), "--out", str(tmp_path / "vb")]) == 0
    assert sorted(p for _, _, p in fitted) == ["plan", "plan"]  # a plan of the same size: only its own fits
    assert "6 fits taken from" in capsys.readouterr().out
    runs = [json.loads(x) for x in (tmp_path / "vb" / "runs.jsonl").read_text().splitlines()]
    assert {r["plan"] for r in runs} == {str((tmp_path / "b.csv").resolve())}  # kept as this verification's
    assert sum("reused_from" in r for r in runs) == 6
    fitted.clear()
    assert main([*common, "--plan", str(tmp_path / "b.csv"), "--reuse", str(tmp_path / "va"), "--out", str(tmp_path / "vb")]) == 0
    assert fitted == []  # resumed: nothing to fit, nothing taken twice
    assert len((tmp_path / "vb" / "runs.jsonl").read_text().splitlines()) == 8
    assert main([*common, "--plan", str(tmp_path / "c.csv"), "--reuse", str(tmp_path / "vb"), "--out", str(tmp_path / "vc")]) == 0
    assert sorted(p for _, _, p in fitted) == ["plan"] * 2 + ["random-0"] * 2 + ["stratified"] * 2  # another size
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "runs.jsonl").write_text('{"programme": "full"}\nnot json\n')
    for reuse, message in (("missing", "no run log"), ("bad", "runs.jsonl, line 2"), ("vd", "is --out itself")):
        (tmp_path / "vd").mkdir(exist_ok=True)
        argv = [*common, "--plan", str(tmp_path / "c.csv"), "--reuse", str(tmp_path / reuse), "--out", str(tmp_path / "vd")]
        assert main(argv) == 2
        assert message in capsys.readouterr().err
    assert list((tmp_path / "vd").iterdir()) == []  # nothing written


@pytest.mark.parametrize(
    "text, message",
    [
        ("ukc,test_type,speed_ratio,n_ratio,delta_deg,drift_deg,samples\n1.0,zigzag,,1.0,,,\n", "line 2, column 'test_type'"),
        ("ukc,test_type,speed_ratio,n_ratio,delta_deg,drift_deg,samples\n1.0,bollard,,one,,,\n", "line 2, column 'n_ratio'"),
        (
            "ukc,test_type,speed_ratio,n_ratio,delta_deg,drift_deg,samples\n1.0,bollard,,1.0,5,,\n",
            "line 2: a bollard test has no",
        ),
        ("ukc,test_type,speed_ratio,n_ratio,delta_deg,drift_deg,samples\n0,bollard,,1.0,,,\n", "line 2, column 'ukc'"),
        ("ukc,test_type,speed_ratio\n1.0,bollard,\n", "missing column"),
        ("ukc,test_type,speed_ratio,n_ratio,delta_deg,drift_deg,samples\n1.0,straight,1.0,1.0,,,7.5\n", "column 'samples'"),
    ],
)
def test_a_bad_plan_file_names_the_line_and_column(tmp_path, text, message):
    path = tmp_path / "plan.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_plan(path)


# ---------------------------------------------------------------- the information blocks


@pytest.fixture(scope="module")
def small_info(kcs):
    return candidate_information(kcs, "small", noise=(0.02, 0.05, 0.0015))


def test_each_block_is_the_whitened_jacobian_of_its_tests_forces(kcs, small_info):
    """F_t = J_t^T Sigma^-1 J_t with J_t from jax.jacfwd of the model's forces in theta (not the probes)."""
    from rudderjax.model import evaluate
    from rudderjax.parameters import parameters

    info = small_info
    theta, _, rebuild = parameters(info.coefficients)
    cols = np.flatnonzero(info.free)
    for t in (0, 7, 21):
        s = run_samples(info.tests[t], u_ref=float(kcs.u_ref), n_ref=float(kcs.n_ref), L_pp=float(kcs.L_pp))

        def forces(x, s=s):
            f = evaluate(
                kcs,
                rebuild(theta.at[cols].set(x)),
                *(jnp.asarray(s[k]) for k in ("u", "v", "r", "n")),
                jnp.deg2rad(jnp.asarray(s["delta"])),
            )
            return jnp.concatenate([f.F_X / info.noise[0], f.F_Y / info.noise[1], f.F_Q / info.noise[2]])

        J = np.asarray(jax.jacfwd(forces)(theta[cols]))
        np.testing.assert_allclose(info.block(t), J.T @ J, rtol=1e-7, atol=1e-7 * np.abs(J.T @ J).max())


def test_the_information_holds_w_T_and_the_torque_tables_the_model_does_not_read(small_info):
    names = small_info.names
    assert not any(n.startswith("w_T") or n == "swirl" for n in names)
    assert not any(n.startswith(("torque.c_P_alpha", "torque.F_Q_eps")) for n in names)  # 5.3 does not read them
    assert any(n.startswith("torque.F_Q_beta") for n in names)
    np.testing.assert_allclose(small_info.prior, small_info.prior.T)
    assert np.linalg.eigvalsh(small_info.prior).min() > 0  # the ridge makes every design invertible


# ---------------------------------------------------------------- the designs, on random blocks with exact answers


def _random_info(n=24, p=14, seed=0) -> Information:
    rng = np.random.default_rng(seed)
    support, factor = [], []
    for _ in range(n):
        s = np.sort(rng.choice(p, size=int(rng.integers(2, 7)), replace=False))
        support.append(s)
        factor.append(50.0 * rng.standard_normal((int(rng.integers(1, 5)), s.size)))
    tests = [CaptiveTest("bollard", n_ratio=float(k + 1)) for k in range(n)]
    A = rng.standard_normal((p, p))
    info = Information(
        tests=tests,
        samples=np.ones(n, int),
        names=[f"lateral.K_m@+{k}deg" for k in range(p)],
        theta=rng.uniform(0.2, 1.0, p),
        support=support,
        factor=factor,
        prior=1e-3 * (A @ A.T) + 1e-3 * np.eye(p),
        noise=np.ones(3),
        smoothness=0.01,
        coefficients=None,
        index=None,
        free=np.ones(p, bool),
        data_diagonal=np.ones(p),
    )
    return info


def _value(info, crit, counts):
    F = info.total(counts)
    return crit.value(np.linalg.inv(F), F)


@pytest.mark.parametrize("kind", ["A-rel", "V", "D", "Ds"])
def test_block_update_gains_equal_the_criterion_recomputed(kind):
    info = _random_info()
    crit = criterion_named(kind, ["lateral.K_m"]).bind(info)
    counts = np.zeros(len(info.tests))
    counts[[1, 5, 9]] = 1
    C = np.linalg.inv(info.total(counts))
    gains = _gains(_Groups(info), C, crit, len(info.tests))
    G = crit.second(C)
    for t in range(len(info.tests)):
        more = counts.copy()
        more[t] += 1
        exact = _value(info, crit, counts) - _value(info, crit, more)
        np.testing.assert_allclose(gains[t], exact, rtol=1e-5, atol=1e-12)  # exact: a difference of two criteria loses digits
        np.testing.assert_allclose(_gain_one(info, C, G, crit, t), gains[t], rtol=1e-10, atol=1e-14)


def test_lazy_greedy_is_the_plain_greedy_for_d():
    """log det is submodular: the lazy greedy takes the same tests as evaluating every gain at every step."""
    info = _random_info(seed=3)
    d = select_tests(info, 8, criterion=criterion_named("D"), exchange=False, reference=info)
    crit = criterion_named("D").bind(info)
    counts, order = np.zeros(len(info.tests)), []
    for _ in range(8):
        C = np.linalg.inv(info.total(counts))
        g = np.where(counts == 0, _gains(_Groups(info), C, crit, len(info.tests)), -np.inf)
        order.append(int(np.argmax(g)))
        counts[order[-1]] = 1
    assert d.path_tests == order


@pytest.mark.parametrize("kind", ["A-rel", "V", "D"])
def test_exchange_never_worsens_and_the_relaxed_bound_holds(kind):
    info = _random_info(seed=5)
    greedy = select_tests(info, 6, criterion=criterion_named(kind), exchange=False, reference=info)
    swapped = select_tests(info, 6, criterion=criterion_named(kind), exchange=True, reference=info)
    assert swapped.value <= greedy.value + 1e-12
    cert = relaxed(info, 6, swapped.counts, criterion=criterion_named(kind), reference=info, iterations=200)
    assert cert["bound"] <= cert["relaxed"] + 1e-12 <= cert["plan"] + 2e-12
    assert 0 < cert["efficiency"] <= 1
    crit = criterion_named(kind).bind(info)
    rng = np.random.default_rng(0)
    for _ in range(30):  # no plan of the budget beats the bound
        counts = np.zeros(len(info.tests))
        counts[rng.choice(len(info.tests), 6, replace=False)] = 1
        assert _value(info, crit, counts) >= cert["bound"] - 1e-12


def test_repeats_costs_and_budget():
    info = _random_info(seed=7)
    d = select_tests(info, 10, repeats=True, reference=info)
    assert d.counts.sum() == 10 and d.counts.max() >= 1
    costs = np.where(np.arange(len(info.tests)) % 2 == 0, 3.0, 1.0)
    c = select_tests(info, 9, costs=costs, reference=info)
    assert float(costs @ c.counts) <= 9 + 1e-12 and c.counts.max() == 1
    with pytest.raises(ValueError, match="exceeds the cost of every candidate"):
        select_tests(info, 100, reference=info)
    with pytest.raises(ValueError, match="Ds needs"):
        Ds(())


def test_a_cap_on_repeated_runs_holds_in_the_plan_and_its_certificate():
    info = _random_info(seed=7)
    free = select_tests(info, 40, repeats=True, reference=info)
    assert free.counts.max() > 2  # unlimited repeats concentrate: the cap below binds
    capped = select_tests(info, 40, repeats=True, max_runs=2, reference=info)
    assert capped.counts.sum() == 40 and capped.counts.max() == 2
    cert = relaxed(info, 40, capped.counts, repeats=True, max_runs=2, reference=info, iterations=200)
    assert cert["bound"] <= cert["plan"] + 1e-12 and 0 < cert["efficiency"] <= 1
    # the capped relaxation lies above the uncapped plan here (0.301 against 0.219): a bound that ignored the
    # cap could not, as it would bound the uncapped plans too
    assert cert["bound"] > free.value
    crit = criterion_named("V").bind(info)
    rng = np.random.default_rng(1)
    for _ in range(30):  # no plan with at most two runs of a test beats the capped bound
        counts = np.zeros(len(info.tests))
        np.add.at(counts, rng.choice(2 * len(info.tests), 40, replace=False) % len(info.tests), 1)
        assert counts.max() <= 2 and _value(info, crit, counts) >= cert["bound"] - 1e-12
    with pytest.raises(ValueError, match=r"together run 2 times \(48\); allow more runs of a test"):
        select_tests(info, 49, repeats=True, max_runs=2, reference=info)
    for bad in (0, 1.5, float("inf"), float("nan"), True, "2"):
        with pytest.raises(ValueError, match="max_runs must be a whole number"):
            select_tests(info, 10, repeats=True, max_runs=bad, reference=info)
    with pytest.raises(ValueError, match="max_runs needs repeats"):
        select_tests(info, 10, max_runs=2, reference=info)


def test_stratified_fills_the_budget_in_the_papers_proportions():
    tests = programme("paper")
    counts = stratified_design(tests, 139)
    assert counts.sum() == 139
    for kind in ("straight", "drift", "yaw"):
        share = sum(t.test_type == kind for t in tests) / len(tests)
        chosen = sum(c for c, t in zip(counts, tests) if t.test_type == kind) / 139
        assert abs(chosen - share) < 0.01


def test_a_plan_of_the_small_pool_beats_random_programmes(kcs, small_info):
    """On the real model's information, each criterion's plan beats every random programme on what it
    optimises: A-rel on the median SE ratio, V on the mean prediction variance."""
    from rudderjax.planning.design import random_design

    rng = np.random.default_rng(1)
    draws = [random_design(len(small_info.tests), 10, rng) for _ in range(10)]
    d = select_tests(small_info, 10, criterion=criterion_named("A-rel"), reference=small_info, max_passes=1)
    plan = evaluate_design(small_info, d.counts)
    randoms = [evaluate_design(small_info, counts)["se_ratio_median"] for counts in draws]
    assert plan["se_ratio_median"] < min(randoms)
    assert plan["se_ratio_median"] >= 1.0 - 1e-9  # a subset never beats the whole programme on its median
    crit = criterion_named("V").bind(small_info)
    v = select_tests(small_info, 10, criterion=criterion_named("V"), reference=small_info, max_passes=1)
    assert _value(small_info, crit, v.counts) < min(_value(small_info, crit, counts) for counts in draws)
    full = evaluate_design(small_info, np.ones(len(small_info.tests)))
    assert full["se_ratio_median"] == pytest.approx(1.0) and full["identifiable"] == full["reference_identifiable"]


def test_a_measured_campaigns_runs_are_candidates_with_their_own_samples(kcs, small_info):
    """The information of a campaign's tests equals that of the programme it was run from (same samples)."""
    campaign = generate_campaign(kcs, ukc=(1.0,), size="small", noise=0.02, seed=2)
    info = candidate_information(kcs, campaign, noise=small_info.noise)
    assert [t.test_id for t in info.tests] == list(dict.fromkeys(campaign.test_id.tolist()))
    assert [t.test_type for t in info.tests] == [t.test_type for t in small_info.tests]
    for a, b in zip(info.factor, small_info.factor):
        np.testing.assert_allclose(a.T @ a, b.T @ b, rtol=1e-9, atol=1e-9 * np.abs(b.T @ b).max())
    d = select_tests(info, 5, criterion=criterion_named("V"), reference=info, max_passes=1)
    assert d.counts.sum() == 5


def test_the_robust_criterion_averages_over_prior_sets():
    """Averaging over copies of one prior is that prior's plan; over two priors, a plan of the mean criterion."""
    info = _random_info(seed=11)
    single = select_tests(info, 5, criterion=criterion_named("D"), reference=info, exchange=False)
    double = select_tests([info, info], 5, criterion=criterion_named("D"), reference=info, exchange=False)
    assert double.path_tests == single.path_tests
    other = dataclasses.replace(info, factor=[2.0 * f if k % 2 else f for k, f in enumerate(info.factor)])
    both = select_tests([info, other], 5, criterion=criterion_named("D"), reference=info)
    crit = criterion_named("D").bind(info)
    mean = lambda c: 0.5 * (_value(info, crit, c) + _value(other, crit, c))  # noqa: E731
    assert np.isclose(both.value, mean(both.counts))
    assert mean(both.counts) <= mean(single.counts) + 1e-12  # the robust plan is no worse on the mean criterion
