"""Steering physics (issue 16): the hydraulic lock holds the rate limit, the rudder stops, the damping
settings ("paper" is (5.10) exactly), the ship file's [steering] section, and the default torque that
gives the paper's Fig. 19b rudder. Full-scale KCS, ukc 100 %, float64."""

import math
from importlib import resources

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rudderjax as rj
from rudderjax import steering as st
from rudderjax.app.steering_cases import steer_case
from rudderjax.app.steering_scenario import build_scenario
from rudderjax.io import InputError

DEG = math.pi / 180.0
N = 2000
TORQUES = jnp.array([1e3, 1e4, 1e5, 1e6])  # N m: 1, 10, 100, 1000 kNm


@pytest.fixture(scope="module")
def full():
    ship = rj.load_ship("kcs-full")
    return ship, ship.coefficients[1.0]


def _batch(full, gear, motion, order, delta0, dt):
    ship, c = full
    gears = jax.vmap(lambda Q: eqx.tree_at(lambda g: g.Q_max, gear, Q))(TORQUES)
    return jax.vmap(lambda g: st.simulate(ship, c, g, motion, order, delta0=delta0, dt=dt, n_steps=N))(gears)


def test_rate_never_above_the_limit_while_the_gear_works(full):
    """1, 10, 100, 1000 kNm: a +-10 deg zigzag at the approach condition and a 35 -> -35 deg step at full
    speed, where the water first drives the rudder (up to 1222 kNm) and then holds it back."""
    ship, c = full
    gear = st.ship_gear(ship)
    limit = float(gear.max_rate)
    approach = st.ShipMotion.constant(u=float(ship.u_ref), n=float(ship.n_ref))
    zig = _batch(full, gear, approach, st.zigzag_order(10.0, n_orders=3), 0.0, 0.04)  # 80 s
    u, n = st.full_speed_condition(ship)
    # the step as a four-knot table (two no-op steps at the end), so that both batches share one compile
    hard_over = st.table_order([0.0, 0.0, 1e3, 2e3], [35.0, -35.0, -35.0, -35.0])
    step = _batch(full, gear, st.ShipMotion.constant(u=u, n=n), hard_over, 35 * DEG, 0.02)
    for runs in (zig, step):
        top = np.max(np.abs(np.asarray(runs.rate)), axis=1)
        assert np.all(top <= limit * (1 + 1e-9)), np.rad2deg(top)
        assert top[-1] > 0.999 * limit  # with 1000 kNm the rudder does move at the limit
    # 1 kNm at full speed: carried to where the water turns against it, then stalled where the water's
    # torque reaches the gear's, F_Q = -Q_avail, and held there by the lock (never pushed past it)
    grid = jnp.deg2rad(jnp.linspace(0.0, 15.0, 150_001))
    excess = np.asarray(rj.evaluate(ship, c, u, 0.0, 0.0, n, grid).F_Q + gear.available_torque(grid) * 1e3 / gear.Q_max)
    stall = float(grid[np.argmax(excess > 0)])
    d = np.asarray(step.delta[0])
    assert stall <= d[-1] < stall + 0.01 * DEG and abs(float(step.rate[0, -1])) < 1e-5 * limit
    # the water drives the 1 kNm gear's rudder from 35 deg, but no faster than ordered: at the rate limit
    # from 1 s to 4 s (35 -> 26 deg; nearer 7.7 deg its help falls towards the damping torque at that rate)
    assert np.ptp(np.asarray(step.rate[0])[50:200]) < 1e-6 * limit


def test_free_rudder_without_a_stable_zero_ends_at_a_stop(full):
    ship, c = full
    # overbalanced at every angle (c_P = -0.3 chord on the default's knots: the runs share its compile)
    over = eqx.tree_at(lambda x: x.torque.c_P_eps.values, c, np.full(len(c.torque.c_P_eps.knots), -0.3))
    u, n = float(ship.u_ref), float(ship.n_ref)
    zeros = st.torque_free_angles(ship, over, u=u, n=n, delta_min_deg=-37.0, delta_max_deg=37.0)
    assert not any(z["stable"] for z in zeros)
    motion, stop = st.ShipMotion.constant(u=u, n=n), 37 * DEG
    for gear in (st.ship_gear(ship), st.ship_gear(ship, damping_model="paper")):  # damped, and (5.10) exactly
        assert float(gear.stop) == pytest.approx(stop)
        run = st.simulate(ship, over, gear, motion, st.step_order(0.0), st.oil_loss(-10.0), delta0=-10 * DEG, dt=0.02, n_steps=N)
        assert float(run.delta[-1]) == -float(gear.stop) and float(run.rate[-1]) == 0.0  # on the stop, at rest: inelastic
        assert np.all(np.abs(np.asarray(run.delta)) <= float(gear.stop))
    assert float(rj.evaluate(ship, over, u, 0.0, 0.0, n, -stop).F_Q) > 0  # the water holds it against the stop


def test_paper_setting_is_5_10_exactly(full):
    """damping_model="paper": after the oil loss the right-hand side is -F_Q/I (5.10), and a run matches an
    independent integration of delta'' = -F_Q(delta)/I (scipy, F_Q on a fine grid)."""
    ship, c = full
    u, n = float(ship.u_ref), float(ship.n_ref)
    paper = st.ship_gear(ship, damping_model="paper")
    assert paper.damping_model == "paper" and st.ship_gear(ship).damping_model == "thin-aerofoil"
    assert float(paper.pitch_damping) == float(paper.damping) == float(paper.friction_arm) == 0.0
    with pytest.raises(ValueError, match="paper"):
        st.SteeringGear("piston", damping_model="paper", pitch_damping=0.1)
    motion, order, fail = st.ShipMotion.constant(u=u, n=n), st.step_order(0.0), st.oil_loss(-10.0)
    deltas, rates = jnp.deg2rad(jnp.array([-10.0, 3.0, 20.0])), jnp.deg2rad(jnp.array([2.0, -15.0, 8.0]))
    for gear, is_paper in ((paper, True), (st.ship_gear(ship), False)):
        g = jax.vmap(lambda d, w, gear=gear: st.gear_torques(ship, c, gear, motion, order, fail, 5.0, d, w))(deltas, rates)
        exact = -np.asarray(g.F_Q) / float(gear.inertia)
        assert np.allclose(np.asarray(g.accel), exact, rtol=1e-12, atol=0) == is_paper
        np.testing.assert_allclose(np.asarray(g.Q_SG), 0.0, atol=1e-6)
    run = st.simulate(ship, c, paper, motion, order, fail, delta0=-10 * DEG, dt=0.01, n_steps=N)
    grid = np.deg2rad(np.linspace(-12.0, 30.0, 42_001))
    F_Q = np.asarray(rj.evaluate(ship, c, u, 0.0, 0.0, n, grid).F_Q)
    I = float(paper.inertia)
    ref = solve_ivp(
        lambda t, y: [y[1], -np.interp(y[0], grid, F_Q) / I],
        (0.0, 20.0),
        [-10 * DEG, 0.0],
        t_eval=np.asarray(run.t),
        rtol=1e-10,
        atol=1e-12,
        max_step=0.01,
    )
    # RK4 at dt = 0.01 s through the kinks of the tables: 0.0024 deg after 20 s and six swings (measured)
    assert np.max(np.abs(np.asarray(run.delta) - ref.y[0])) < 5e-3 * DEG


def _ship_file(tmp_path, steering: str, name="s.toml"):
    text = (resources.files("rudderjax") / "data" / "ships" / "kcs-full.toml").read_text()
    text = text[: text.index("[steering]")] + steering
    path = tmp_path / name
    path.write_text(text)
    return path


def test_steering_section_of_a_ship_file(tmp_path):
    path = _ship_file(
        tmp_path,
        '[steering]\ngear = "rotary-vane"\nQ_max_kNm = 800.0\nmax_rate_deg_s = 3.0\ninertia = 1.2e5\n'
        'damping = "paper"\nstops_deg = 40.0\n',
    )
    ship = rj.load_ship(path)
    g = st.ship_gear(ship)
    assert g.gear == "rotary-vane" and float(g.Q_max) == 8e5 and float(g.inertia) == pytest.approx(1.2e5)
    assert float(g.max_rate) == pytest.approx(3 * DEG) and float(g.stop) == pytest.approx(40 * DEG)
    assert g.damping_model == "paper"
    note = st.gear_source(ship)
    assert str(path) in note and "assumed" not in note
    assert st.ship_gear(ship, "ram", Q_max=1e6).gear == "ram"
    bare = rj.load_ship(_ship_file(tmp_path, "", "bare.toml"))
    assert st.gear_source(bare).startswith("assumed") and "no [steering]" in st.gear_source(bare)
    partial = rj.load_ship(_ship_file(tmp_path, "[steering]\nQ_max = 5e5\n", "partial.toml"))
    assert "assumed: gear, max_rate_deg_s, damping, stops_deg, m_rudder, r_stock" in st.gear_source(partial)
    for text, key in [
        ("[steering]\nQ_maxx = 1.0\n", "steering.Q_maxx"),
        ('[steering]\ngear = "hydraulic"\n', "steering.gear"),
        ("[steering]\nQ_max_kNm = -5.0\n", "steering.Q_max_kNm"),
        ("[steering]\nQ_max = 1.0\nQ_max_kNm = 1.0\n", "steering.Q_max"),
        ("[steering]\ndamping = true\n", "steering.damping"),
        ("[steering]\ninertia = 1e5\nr_stock = 1.0\n", "steering.inertia"),
    ]:
        with pytest.raises(InputError) as e:
            rj.load_ship(_ship_file(tmp_path, text, "bad.toml"))
        assert "bad.toml" in str(e.value) and key in str(e.value), str(e.value)
    for name in st.GEAR_TYPES:  # the ship file accepts every gear type and damping setting of the package
        assert st.ship_gear(rj.load_ship(_ship_file(tmp_path, f'[steering]\ngear = "{name}"\n', "g.toml"))).gear == name
    for name in st.DAMPING_MODELS:
        gear = st.ship_gear(rj.load_ship(_ship_file(tmp_path, f'[steering]\ndamping = "{name}"\n', "d.toml")))
        assert gear.damping_model == name
    # a scenario ordering beyond hard over on a ship whose file sets no stops: the stops 2 deg beyond the order
    doc = {"order": {"t": [0.0, 1.0], "delta_deg": [0.0, 45.0]}}
    assert float(build_scenario(partial, doc).gear.stop) == pytest.approx(47 * DEG)
    assert float(build_scenario(ship, doc).gear.stop) == pytest.approx(40 * DEG)  # the file's stops win


def test_model_scale_outputs_are_in_N_m_and_the_stops_hold(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text("[order]\nt = [0.0, 0.5]\ndelta_deg = [0.0, 45.0]\n[run]\nduration = 8.0\ndt = 0.005\n")
    result = steer_case(str(scenario), "kcs", tmp_path / "out")
    header = (tmp_path / "out" / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert "Q_SG_Nm" in header and "F_Q_Nm" in header and result["torque_unit"] == "N m"
    assert "Q_max_Nm" in result["gear"] and result["gear"]["Q_max_Nm"] == pytest.approx(0.1267936658)
    # kcs has stops_deg = 37 in its [steering]: the order of 45 deg ends on the stop, not beyond
    assert result["max_delta_deg"] == pytest.approx(37.0, abs=1e-9)
    assert result["max_rate_deg_s"] <= result["gear"]["max_rate_deg_s"] * (1 + 1e-9)


def test_default_torque_gives_a_stable_rudder_resting_at_7_5_deg(full):
    ship, c = full
    u, n = float(ship.u_ref), float(ship.n_ref)
    d = np.linspace(-37.0, 37.0, 7401)  # the grid of torque_free_angles over the stops: one compile each
    F_Q = np.asarray(rj.evaluate(ship, c, u, 0.0, 0.0, n, np.deg2rad(d)).F_Q)
    assert np.all(np.diff(F_Q[np.abs(d) <= 5.0]) > 0)  # stable at small angles ahead: dF_Q/d delta > 0
    zeros = st.torque_free_angles(ship, c, u=u, n=n, delta_min_deg=-37.0, delta_max_deg=37.0)
    assert len(zeros) == 1 and zeros[0]["stable"] and abs(zeros[0]["delta_deg"] - 7.5) < 0.05
    # the set of 0.1.0 under its name: overbalanced, stable zeros at +-34.18 deg
    old = rj.default_coefficients(D_P=float(ship.propeller.D_P), height=float(ship.rudder.height), torque="forward-shift")[1.0]
    F_Q = np.asarray(rj.evaluate(ship, old, u, 0.0, 0.0, n, np.deg2rad(d)).F_Q) / 1e3
    np.testing.assert_allclose(np.interp([5.0, 10.0, 20.0], d, F_Q), [-74.6, -154.6, -271.2], atol=0.06)
    zeros = st.torque_free_angles(ship, old, u=u, n=n, delta_min_deg=-37.0, delta_max_deg=37.0)
    stable = [z["delta_deg"] for z in zeros if z["stable"] and z["delta_deg"] > 0]
    assert stable and abs(stable[0] - 34.18) < 0.01
    with pytest.raises(ValueError, match="torque defaults"):
        rj.default_coefficients(D_P=7.9, height=9.9, torque="fig19a")
