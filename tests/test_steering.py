"""The steering engine (sec. 5.3): the rudder equation (5.7), gear types, failures, the IMO check.

The physics through ``rudderjax.steering``; the cases, files and scenario format through the app's ``steer_case``.
The hydraulic lock, the stops, the damping settings, the [steering] section and the default torque are in
``test_steering_physics.py``.

Full-scale KCS (``kcs-full``), ukc 100 %. Most runs share one compiled simulation (2000 steps, dt traced);
the expected values come from the model's own F_Q, not from numbers written down.
"""

import json
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rudderjax as rj
from rudderjax import steering as st
from rudderjax.app.steering_cases import steer_case
from rudderjax.io import InputError

DT = 0.02
N = 2000  # 40 s
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def full():
    ship = rj.load_ship("kcs-full")
    return ship, ship.coefficients[1.0]


@pytest.fixture(scope="module")
def approach(full):
    ship, _ = full
    return st.ShipMotion.constant(u=float(ship.u_ref), n=float(ship.n_ref))


def _run(full, gear, motion, order, fail=None, delta0=0.0, dt=DT):
    # one static configuration (N steps, a two-knot order, a Failure) so that the runs share a compile
    ship, c = full
    fail = st.no_failure() if fail is None else fail
    return st.simulate(ship, c, gear, motion, order, fail, delta0=delta0, dt=dt, n_steps=N)


def _slope(run, t_a, t_b):
    t, d = np.asarray(run.t), np.asarray(run.delta)
    sel = (t >= t_a) & (t <= t_b)
    return np.polyfit(t[sel], d[sel], 1)[0]


def test_gear_types_and_inertia():
    d = jnp.deg2rad(jnp.array([0.0, 20.0, 35.0]))
    for name, power in st.GEAR_TYPES.items():
        g = st.SteeringGear(name, Q_max=2.0)
        np.testing.assert_allclose(g.available_torque(d), 2.0 * np.cos(np.asarray(d)) ** power, rtol=1e-14)
        assert g.gear == name
    # (5.11): I = 36.64 t * (1.625 m)^2 = 96,752.5 kg m^2; the paper prints 96,748
    assert float(st.SteeringGear().inertia) == pytest.approx(96_748.0, rel=1e-4)
    with pytest.raises(ValueError):
        st.SteeringGear("hydraulic")


def test_ample_torque_follows_the_rate_limit(full):
    ship, c = full
    u, n = st.full_speed_condition(ship)
    gear = st.SteeringGear("rotary-vane", Q_max=1e8)
    run = _run(full, gear, st.ShipMotion.constant(u=u, n=n), st.step_order(-35.0, initial_deg=35.0), delta0=35 * DEG)
    np.testing.assert_allclose(_slope(run, 2.0, 24.0), -float(gear.max_rate), rtol=1e-6)
    t30 = float(st.crossing_time(run.t, run.delta, -30 * DEG))
    # 65 deg at the maximum rate plus the servo's lag tau
    assert abs(t30 - (65 * DEG / float(gear.max_rate) + float(gear.tau))) < 0.01
    assert abs(float(run.delta[-1]) + 35 * DEG) < 1e-4


def test_less_torque_is_slower_monotonically(full):
    ship, c = full
    u, n = st.full_speed_condition(ship)
    gear = st.SteeringGear("rotary-vane", max_rate=2.5 * DEG)
    # the largest torque the water opposes on the way from +35 deg to -30 deg sets the scale
    F_peak = float(-jnp.min(rj.evaluate(ship, c, u, 0.0, 0.0, n, jnp.deg2rad(jnp.linspace(-30, 35, 1301))).F_Q))
    torques = F_peak * np.array([4.0, 1.1, 1.08, 1.06, 1.04, 1.02, 1.01, 0.97])
    res = st.imo_check(ship, c, gear, u=u, n=n, dt=DT, Q_max=torques)
    times = np.asarray(res.time_35_to_30[:, 0])
    ample = 65 / 2.5 + float(gear.tau)
    assert abs(times[0] - ample) < 0.01
    assert np.all(np.diff(times[:-1]) >= -1e-9), times  # never faster with less torque
    slow = times[:-1] > ample + 0.01
    assert slow.sum() >= 3 and np.all(np.diff(times[:-1][slow]) > 0), times  # and strictly slower once torque-bound
    assert np.isinf(times[-1])  # less than the peak: the rudder never gets past it (and, locked, never creeps)
    # the other side (-35 -> +30 deg) meets less of the water's torque (the asymmetric single-screw rudder)
    other = np.asarray(res.time_35_to_30[:, 1])
    assert np.all(np.diff(other) >= -1e-9) and np.all(other <= times + 1e-9), (other, times)
    # the batched run equals a single run
    single = st.imo_check(ship, c, eqx.tree_at(lambda g: g.Q_max, gear, jnp.asarray(torques[4])), u=u, n=n, dt=DT)
    np.testing.assert_allclose(float(single.time_35_to_30[0]), times[4], rtol=1e-12)


def test_frozen_rudder_stays_put(full, approach):
    gear = st.SteeringGear("piston")
    run = _run(full, gear, approach, st.step_order(20.0), st.frozen(4.0))
    t, d = np.asarray(run.t), np.asarray(run.delta)
    at_fail = d[np.searchsorted(t, 4.0)]
    after = d[t >= 5.0]
    assert 8 * DEG < at_fail < 10 * DEG  # moving at 2.32 deg/s when it froze
    assert np.ptp(after) < 1e-7
    assert abs(after[-1] - at_fail) < 2 * float(gear.max_rate * gear.tau)


def test_half_pistons_halve_the_rate(full, approach):
    gear = st.SteeringGear("rotary-vane", Q_max=2e7)
    run = _run(full, gear, approach, st.step_order(35.0, initial_deg=-35.0), st.half_pistons(8.0), delta0=-35 * DEG)
    full_rate, half_rate = _slope(run, 1.0, 7.5), _slope(run, 9.0, 30.0)
    np.testing.assert_allclose(full_rate, float(gear.max_rate), rtol=1e-5)
    np.testing.assert_allclose(half_rate, 0.5 * float(gear.max_rate), rtol=1e-5)


def test_oil_loss_settles_at_a_stable_zero_of_F_Q(full, approach):
    ship, c = full
    u, n = float(ship.u_ref), float(ship.n_ref)
    zeros = st.torque_free_angles(ship, c, u=u, n=n, delta_min_deg=-37.0, delta_max_deg=37.0)
    stable = np.array([z["delta_deg"] for z in zeros if z["stable"]])
    assert stable.size >= 1
    gear = st.SteeringGear("piston")
    starts = jnp.deg2rad(jnp.array([-10.0, 10.0, 25.0, -30.0]))
    # held at the start angle, oil pressure lost at t = 1 s: (5.10); batched over the start angles. The
    # damped approach to the weakly stable zero is slow (5 times critical damping): 100 s at dt = 0.05 s
    runs = jax.vmap(
        lambda d0: st.simulate(
            ship,
            c,
            gear,
            approach,
            st.RudderOrder(jnp.zeros(2), jnp.stack([d0, d0]), jnp.asarray(0.05)),
            st.oil_loss(1.0),
            delta0=d0,
            dt=0.05,
            n_steps=N,
        )
    )(starts)
    final = runs.delta[:, -1]
    assert np.all(np.abs(np.asarray(runs.rate[:, -1])) < 1e-6)
    f = rj.evaluate(ship, c, u, 0.0, 0.0, n, final)
    assert np.all(np.abs(np.asarray(f.F_Q)) < 1.0)  # N m, against torques of 1e5 N m
    slope = jax.vmap(jax.grad(lambda d: rj.evaluate(ship, c, u, 0.0, 0.0, n, d).F_Q))(final)
    assert np.all(np.asarray(slope) > 0)  # dF_Q/d delta > 0: stable
    for d in np.rad2deg(np.asarray(final)):
        assert np.min(np.abs(stable - d)) < 0.01
    # the gear does nothing once the failure has switched on
    assert np.max(np.abs(np.asarray(runs.Q_SG[:, np.asarray(runs.t[0]) > 3.0]))) < 1e-3


def test_free_running_conserves_energy_without_damping(full, approach):
    ship, c = full
    u, n = float(ship.u_ref), float(ship.n_ref)
    gear = st.SteeringGear("piston", damping_model="paper")
    free = st.oil_loss(-10.0)  # failed before the start: Q_SG = 0 throughout, (5.10)
    # from -10 deg the swing stays inside the stops (a stop would take energy out: inelastic)
    run = st.simulate(ship, c, gear, approach, st.step_order(0.0), free, delta0=-10 * DEG, dt=0.01, n_steps=N)
    d, w = np.asarray(run.delta), np.asarray(run.rate)
    assert np.ptp(d) > 10 * DEG  # it swings
    grid = np.linspace(d.min() - 1e-3, d.max() + 1e-3, 100_001)
    F_Q = np.asarray(rj.evaluate(ship, c, u, 0.0, 0.0, n, grid).F_Q)
    V = np.concatenate([[0.0], np.cumsum(0.5 * (F_Q[1:] + F_Q[:-1]) * np.diff(grid))])  # potential: dV/d delta = F_Q
    kinetic = 0.5 * float(gear.inertia) * w**2
    E = kinetic + np.interp(d, grid, V)
    assert np.max(np.abs(E - E[0])) < 2e-3 * kinetic.max()
    assert E[-1] - E[0] < 1e-3 * kinetic.max()  # no spurious gain


def test_integrator_converges_as_the_step_shrinks(full):
    ship, c = full
    u, n = st.full_speed_condition(ship)
    gear = st.SteeringGear("piston", Q_max=1.6e6, max_rate=2.5 * DEG)
    motion, order = st.ShipMotion.constant(u=u, n=n), st.step_order(-35.0, initial_deg=35.0)
    # N steps each, so one compile: the common window is the reference's 10 s (past the torque peak)
    ref, mid, coarse = (_run(full, gear, motion, order, delta0=35 * DEG, dt=dt) for dt in (0.005, 0.01, 0.04))
    d_ref = np.asarray(ref.delta)
    e_mid = np.max(np.abs(np.asarray(mid.delta)[: N // 2 + 1] - d_ref[::2]))
    e_coarse = np.max(np.abs(np.asarray(coarse.delta)[: N // 8 + 1] - d_ref[::8]))
    assert e_mid < e_coarse
    assert e_mid < 1e-4 * DEG and e_coarse < 1e-2 * DEG


def test_batched_failure_times_equal_single_runs(full, approach):
    gear = st.SteeringGear("ram")
    order = st.step_order(30.0, initial_deg=-30.0)
    t_fail = jnp.array([3.0, 9.5, 20.0])
    batched = jax.vmap(lambda tf: _run(full, gear, approach, order, st.half_pistons(tf), delta0=-30 * DEG))(t_fail)
    for i, tf in enumerate(np.asarray(t_fail)):
        single = _run(full, gear, approach, order, st.half_pistons(float(tf)), delta0=-30 * DEG)
        np.testing.assert_allclose(np.asarray(batched.delta[i]), np.asarray(single.delta), rtol=0, atol=1e-12)
    ends = np.asarray(batched.delta[:, N // 2])
    assert ends[0] < ends[1] < ends[2]  # a later failure: further at t = 20 s


def test_min_torque_of_the_imo_case_passes_and_a_percent_less_fails(full, tmp_path):
    """With the default (stable) rudder, reaching 35 deg on the other side decides ("reach")."""
    ship, c = full
    result = steer_case("imo", "kcs-full", tmp_path, gears=("rotary-vane",), rounds=2, points=8, rel_tol=1e-3, dt=DT)
    assert result["time_ample_torque_default_rate_s"] > 28.0  # 65 deg at 65/28 deg/s plus the lag
    assert (tmp_path / "result.json").is_file() and (tmp_path / "imo.png").is_file()
    assert json.loads((tmp_path / "result.json").read_text()) == result
    assert result["gear"]["Q_max_kNm"] == 1000.0 and result["torque_unit"] == "kN m"
    entry = result["gears"][0]
    assert {"gear", "time_35_to_30_s", "passes", "min_torque_kNm", "max_rate_deg_s"} <= set(entry)
    assert entry["gear"] == "rotary-vane" and entry["binding"] == "reach"
    assert entry["max_rate_deg_s"] <= result["max_rate_deg_s"] * (1 + 1e-9)  # the lock holds the rate
    u, n = st.full_speed_condition(ship)
    gear = st.default_gear("rotary-vane", max_rate=result["max_rate_deg_s"] * DEG)
    Q = entry["min_torque_kNm"] * 1e3

    def check(Q):
        return st.imo_check(ship, c, eqx.tree_at(lambda g: g.Q_max, gear, jnp.asarray(Q)), u=u, n=n, dt=DT)

    at = check(Q)
    assert bool(jnp.all(at.passes)) and np.all(np.asarray(at.time_35_to_30) <= 28.0)
    assert not bool(jnp.all(check(0.99 * Q).passes))  # the harder side fails (the other one is easier)
    assert entry["passes"] == bool(jnp.all(check(1e6).passes))


class _Threshold:
    """A stand-in for the IMO search: passes from ``Q_pass`` on, within the time limit from ``Q_time``; counts runs."""

    def __init__(self, Q_pass, Q_time):
        self.Q_pass, self.Q_time, self.runs = Q_pass, Q_time, []

    def passes(self, Qs):
        Qs = np.asarray(Qs, float)
        self.runs.append(Qs.size)
        return Qs >= self.Q_pass, Qs >= self.Q_time


@pytest.mark.parametrize("points", [1, 2, 3, 8, 12, 15])
def test_batched_pass_fail_bisection_is_the_sequential_one(points):
    """The bisection that runs several of its steps per batch (a tree of midpoints, the bracket's width) ends
    on exactly the bracket of the one-midpoint-at-a-time bisection, in about 1/depth of the runs."""
    from rudderjax.steering.imo import _bisect_pass_fail

    rng = np.random.default_rng(points)
    depth = int(math.log2(points + 1))
    for a0, b0, rel_tol in [(0.0, 1e6, 1e-5), (1.9e6, 2.0e6, 1e-5), (3.0, 7.0, 1e-3), (1.0, 1.0 + 1e-9, 1e-5)]:
        for Q_pass in rng.uniform(a0, b0, 5):
            a, b, steps = a0, b0, 0
            while b - a > rel_tol * b:  # the plain bisection, one midpoint per run
                mid = 0.5 * (a + b)
                a, b = (a, mid) if mid >= Q_pass else (mid, b)
                steps += 1
            search = _Threshold(Q_pass, Q_pass)
            assert _bisect_pass_fail(search, a0, b0, rel_tol, points) == (a, b)
            assert all(n == points for n in search.runs) and len(search.runs) == -(-steps // depth)


def test_bracket_reports_the_time_check_at_its_low_end():
    """The bracket returns, with (lo, hi), whether every side's time was within the limit at lo (the run
    it already made there), or None where lo was never run; None where the upper end fails."""
    from rudderjax.steering.imo import _bracket

    search = _Threshold(Q_pass=0.537, Q_time=0.3)
    lo, hi, within = _bracket(search, 0.0, 1.0, 12, 3)
    assert lo < 0.537 <= hi and hi - lo == pytest.approx(1 / 12**3) and within is True
    assert _bracket(_Threshold(0.537, 0.6), 0.0, 1.0, 12, 3)[2] is False
    assert _bracket(_Threshold(1e-9, 0.0), 0.0, 1.0, 12, 2)[::2] == (0.0, None)  # lo is still Q_lo: not run
    assert _bracket(_Threshold(2.0, 0.0), 0.0, 1.0, 12, 3) is None


def test_min_torque_where_time_binds_gives_28_s_and_its_gradient(full):
    """With the 0.1.0 torque set ("forward-shift": overbalanced, the water's torque peaks on the way back
    through small angles) the 28 s decide: Newton on the crossing time, d t/d Q by jax.grad."""
    ship, _ = full
    c = rj.default_coefficients(D_P=float(ship.propeller.D_P), height=float(ship.rudder.height), torque="forward-shift")[1.0]
    u, n = st.full_speed_condition(ship)
    gear = st.default_gear("rotary-vane", max_rate=2.5 * DEG)
    one = dict(u=u, n=n, dt=DT, sides=(1.0,))  # the 0.1.0 set is symmetric: one side is the other's mirror
    m = st.min_passing_torque(ship, c, gear, rounds=2, points=8, **one)
    assert m.binding == "time"

    def check(Q):
        return st.imo_check(ship, c, eqx.tree_at(lambda g: g.Q_max, gear, jnp.asarray(Q)), **one)

    assert np.all(np.abs(np.asarray(check(m.Q_min).time_35_to_30) - 28.0) < 1e-3)
    assert bool(jnp.all(check(1.01 * m.Q_min).passes)) and not bool(jnp.any(check(0.99 * m.Q_min).passes))
    h = 2e3  # the gradient used by the Newton polish agrees with a central difference
    fd = (float(jnp.max(check(m.Q_min + h).time_35_to_30)) - float(jnp.max(check(m.Q_min - h).time_35_to_30))) / (2 * h)
    np.testing.assert_allclose(m.dtime_dQ, fd, rtol=2e-2)


def test_steer_case_oil_loss_ends_near_the_papers_7_5_deg(full, tmp_path):
    """Fig. 19b with the default coefficients: from -10 deg the free rudder ends within 2 deg of +7.5 deg;
    without damping ((5.10) exactly) it swings about an average within 2 deg of it."""
    result = steer_case("oil-loss", "kcs-full", tmp_path, duration=80.0, dt=0.04, save_every=1)
    for name in ("result.json", "timeseries.csv", "oil_loss.png"):
        assert (tmp_path / name).is_file(), name
    assert {"final_delta_deg", "torque_free_delta_deg", "gear_source", "gear", "paper"} <= set(result)
    assert abs(result["final_delta_deg"] - 7.5) < 2.0 and not result["ends_at_stop"]
    assert abs(result["final_delta_deg"] - result["torque_free_delta_deg"]) < 0.01
    paper = result["paper"]
    assert paper["swings"] >= 5 and abs(paper["mean_delta_deg"] - 7.5) < 2.0
    assert paper["min_delta_deg"] > -10.1 and paper["max_delta_deg"] > 20.0  # it swings, energy kept
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "delta_deg", "rate_deg_s"] and "Q_SG_kNm" in header and "paper_delta_deg" in header


def test_scenario_file(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        '[gear]\ntype = "ram"\nQ_max_kNm = 800.0\n[order]\nt = [0.0, 2.0]\ndelta_deg = [0.0, 5.0]\n'
        '[failure]\nkind = "frozen"\nt_fail = 3.0\n[run]\nduration = 40.0\ndt = 0.02\n'
    )
    result = steer_case(str(scenario), "kcs-full", tmp_path / "out")
    assert (tmp_path / "out" / "scenario.png").is_file()
    # ordered to 5 deg at 2 s, frozen at 3 s after about a second at 2.32 deg/s
    assert 1.5 < result["final_delta_deg"] < 3.0


def test_scenario_file_errors_name_file_and_key(tmp_path):
    for text, needle in [
        ("[run]\ndurration = 10\n", "run.durration"),
        ("[failure]\nkind = 'oil-loss'\ntfail = 3.0\n", "failure.tfail"),
        ("[motion]\nt = [0.0, 10.0]\nu = [1.0, 1.0]\n", "motion.n"),
        ("[gear]\nQ_max_kNm = 'lots'\n", "ValueError"),
        ("[wind]\nspeed = 3\n", "wind"),
    ]:
        p = tmp_path / "bad.toml"
        p.write_text(text)
        with pytest.raises(InputError) as e:
            steer_case(str(p), "kcs-full", tmp_path / "o")
        assert str(p) in str(e.value) and needle in str(e.value), str(e.value)
