"""Manoeuvres end to end (rudderjax.manoeuvring): the MMG model against an independent NumPy transcription,
the sign conversion, the steady approach, transforms (jit, vmap, grad), the steering gear in the loop,
the crash stop, identification, the data files, the loader's errors and the command line.

Short runs and coarse steps on the 7 m KVLCC2 model; the MMG components where the four-quadrant model's
compile time would dominate (about 10 s per configuration on 2 cores). The full-length comparisons are
benchmarks/bench_manoeuvre.py.
"""

import dataclasses
import json
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rudderjax.manoeuvring as mv
from rudderjax.io import InputError


def _names(cls):
    """The field names of a component (its numbers; a ClassVar such as ``name`` is not one)."""
    return [f.name for f in dataclasses.fields(cls)]


def mmg(ship):
    """The MMG standard rudder and thrust polynomial of a manoeuvring ship's data file, as simulate takes them."""
    return dict(rudder=ship.mmg_rudder, propeller=ship.mmg_thrust)


class NumpyMMG:
    """An independent transcription of the MMG standard method (Yasukawa & Yoshimura 2015, eq. (4)-(26)) in
    NumPy, in the MMG's own signs (delta > 0 to starboard), integrated by scipy's RK45 with events for the
    zigzag reversals and the heading crossings. It reads the numbers of a ManoeuvringShip (v'-r' hull form)
    and nothing else of the package. The steering is the same rate-limited servo (a definition of the
    manoeuvre, not of the model)."""

    def __init__(self, ms):
        f = lambda x: float(np.asarray(x))  # noqa: E731
        s = ms.ship
        self.L, self.d, self.rho, self.D = f(s.L_pp), f(s.T), f(s.rho), f(s.propeller.D_P)
        M = ms.mass
        self.m, self.xG, self.IzG, self.mx, self.my, self.Jz = (
            f(getattr(M, k)) for k in ("m", "x_G", "I_zG", "m_x", "m_y", "J_z")
        )
        self.h = {k: f(getattr(ms.hull, k)) for k in mv.Hull.__dataclass_fields__}
        self.p = {k: f(getattr(ms.propeller, k)) for k in _names(mv.PropellerInteraction)}
        self.p |= {k: f(getattr(ms.mmg_thrust, k)) for k in _names(mv.MMGThrust)}
        self.q = {k: f(getattr(ms.interaction, k)) for k in _names(mv.RudderInteraction)}
        self.q |= {k: f(getattr(ms.mmg_rudder, k)) for k in _names(mv.MMGRudder)}
        self.q["eta"] = f(s.propeller.D_P) / f(s.rudder.height)
        self.rate, self.band = f(ms.max_rate), math.radians(1.0)

    def forces(self, u, v, r, n, d):
        h, p, q, L = self.h, self.p, self.q, self.L
        U = math.hypot(u, v)
        vp, rp = v / U, r * L / U
        beta = math.atan2(-v, u)
        k = 0.5 * self.rho * L * self.d * U * U
        X_H = k * (-h["R0"] + h["X_vv"] * vp**2 + h["X_vr"] * vp * rp + h["X_rr"] * rp**2 + h["X_vvvv"] * vp**4)
        Y_H = k * (
            h["Y_v"] * vp
            + h["Y_r"] * rp
            + h["Y_vvv"] * vp**3
            + h["Y_vvr"] * vp**2 * rp
            + h["Y_vrr"] * vp * rp**2
            + h["Y_rrr"] * rp**3
        )
        N_H = (
            k
            * L
            * (
                h["N_v"] * vp
                + h["N_r"] * rp
                + h["N_vvv"] * vp**3
                + h["N_vvr"] * vp**2 * rp
                + h["N_vrr"] * vp * rp**2
                + h["N_rrr"] * rp**3
            )
        )
        bP = beta - p["x_P"] * rp
        C2 = p["C_2_pos"] if bP > 0 else p["C_2_neg"]
        wP = 1 - (1 - p["w_P0"]) * (1 + (1 - math.exp(-p["C_1"] * abs(bP))) * (C2 - 1))
        J = u * (1 - wP) / (n * self.D)
        KT = p["k_0"] + p["k_1"] * J + p["k_2"] * J * J
        X_P = (1 - p["t_P"]) * self.rho * n * n * self.D**4 * KT
        bR = beta - q["l_R"] * rp
        gR = q["gamma_R_pos"] if bR > 0 else q["gamma_R_neg"]
        vR = U * gR * bR
        uR = (
            q["epsilon"]
            * u
            * (1 - wP)
            * math.sqrt(q["eta"] * (1 + q["kappa"] * (math.sqrt(1 + 8 * KT / (math.pi * J * J)) - 1)) ** 2 + 1 - q["eta"])
        )
        aR = d - math.atan2(vR, uR)
        FN = 0.5 * self.rho * q["A_R"] * (uR * uR + vR * vR) * q["f_alpha"] * math.sin(aR)
        X_R = -(1 - q["t_R"]) * FN * math.sin(d)
        Y_R = -(1 + q["a_H"]) * FN * math.cos(d)
        N_R = -(q["x_R"] + q["a_H"] * q["x_H"]) * L * FN * math.cos(d)
        return X_H + X_R + X_P, Y_H + Y_R, N_H + N_R

    def rhs(self, t, y, order, n):
        x0, y0, psi, u, v, r, d = y
        X, Y, N = self.forces(u, v, r, n, d)
        m, xG = self.m, self.xG
        A = np.array([[m + self.mx, 0, 0], [0, m + self.my, xG * m], [0, xG * m, self.IzG + xG * xG * m + self.Jz]])
        b = np.array([X + (m + self.my) * v * r + xG * m * r * r, Y - (m + self.mx) * u * r, N - xG * m * u * r])
        du, dv, dr = np.linalg.solve(A, b)
        dd = self.rate * math.tanh((order - d) / self.band)
        return [u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi), r, du, dv, dr, dd]

    def zigzag(self, angle_deg, check_deg, n, U0, T, reversals=2):
        """First and second overshoots [deg], first order to starboard (MMG delta > 0)."""
        A, c = math.radians(angle_deg), math.radians(check_deg)
        y, t, sign, peaks = [0, 0, 0, U0, 0, 0, 0], 0.0, 1.0, []
        for _ in range(reversals + 1):
            cross = lambda t, y, *a, s=sign: s * y[2] - c  # noqa: E731
            cross.terminal, cross.direction = True, 1
            peak = lambda t, y, *a: y[5]  # noqa: E731
            sol = solve_ivp(self.rhs, (t, T), y, args=(sign * A, n), events=[cross, peak], rtol=1e-10, atol=1e-12)
            peaks += [abs(math.degrees(yy[2])) - check_deg for yy in sol.y_events[1] if abs(yy[2]) > c]
            if not sol.t_events[0].size:
                break
            t, y, sign = sol.t_events[0][0], sol.y_events[0][0], -sign
        return peaks[:reversals]

    def turning(self, angle_deg, n, U0, T):
        """Advance and tactical diameter [m], rudder to starboard."""
        out = []
        for level in (math.pi / 2, math.pi):
            ev = lambda t, y, *a, lv=level: y[2] - lv  # noqa: E731
            ev.terminal = True
            sol = solve_ivp(
                self.rhs, (0, T), [0, 0, 0, U0, 0, 0, 0], args=(math.radians(angle_deg), n), events=[ev], rtol=1e-10, atol=1e-12
            )
            out.append(sol.y_events[0][0])
        return out[0][0], out[1][1]


@pytest.fixture(scope="module")
def model():
    return mv.load_manoeuvring_ship("kvlcc2-model")


@pytest.fixture(scope="module")
def n_mmg(model):
    return float(mv.approach_rate(model, **mmg(model)))


@jax.jit
def _forces_4q(model, u, v, r, n, delta):
    """The four-quadrant rudder's and the MMG rudder's forces (four-quadrant thrust) in one compiled call."""
    a = mv.ship_forces(model, u, v, r, n, delta, rudder=model.mmg_rudder, propeller=mv.FourQuadrantThrust())
    b = mv.ship_forces(model, u, v, r, n, delta, rudder=mv.FourQuadrantRudder(), propeller=mv.FourQuadrantThrust())
    return jnp.stack([a.X_R, a.Y_R, a.N_R]), jnp.stack([b.X_R, b.Y_R, b.N_R])


def test_sign_conversion_once(model):
    """delta > 0 (trailing edge to port) pushes the stern to starboard and turns the bow to port, for both
    rudders; the MMG rudder sees delta_MMG = -delta (mmg_angle) and equals the NumPy transcription there."""
    assert float(mv.mmg_angle(0.3)) == -0.3
    for forces in _forces_4q(model, 1.1, 0.0, 0.0, 11.0, math.radians(10.0)):
        assert float(forces[1]) > 0 and float(forces[2]) < 0
    ref = NumpyMMG(model)
    u, v, r, n = 1.1, -0.05, 0.02, 11.0
    forces = jax.jit(lambda d: jnp.stack(mv.ship_forces(model, u, v, r, n, d, **mmg(model))[7:10]))
    for delta in (-0.4, -0.1, 0.0, 0.2, 0.6):
        np.testing.assert_allclose(forces(delta), ref.forces(u, v, r, n, -delta), rtol=1e-10, atol=1e-9)


def test_four_quadrant_rudder_equals_mmg_rudder_at_small_drift(model):
    """With the KVLCC2's MMG-derived coefficients and open-water table the package's rudder gives the MMG
    rudder's lateral force and moment ahead (to 2 %; the remainder is the profile drag and the k_Hv table)."""
    for delta in (0.1, 0.3, 0.6):
        a, b = _forces_4q(model, 1.17, -0.02, 0.0, 11.85, delta)
        np.testing.assert_allclose(b[1:], a[1:], rtol=0.02)
        np.testing.assert_allclose(b[0], a[0], rtol=0.05)


@pytest.fixture(scope="module")
def zigzag_mmg(model, n_mmg):
    return mv.zigzag(model, 10.0, n=n_mmg, **mmg(model))


def test_mmg_model_equals_numpy_transcription(model, n_mmg, zigzag_mmg):
    """The acceptance test of the MMG components (target: overshoots to 0.2 deg, turning figures to 1 %; held
    here to 0.01 deg and 0.1 %, as the integrator does better than 1e-3 deg)."""
    ref = NumpyMMG(model)
    U0, tau = float(model.U0), model.time_scale
    z = zigzag_mmg
    np.testing.assert_allclose(z.metrics["overshoot_deg"][:2], ref.zigzag(10.0, 10.0, n_mmg, U0, 15 * tau), atol=0.01)
    t = mv.turning_circle(model, 35.0, n=n_mmg, duration=12 * tau, **mmg(model))
    advance, tactical = ref.turning(35.0, n_mmg, U0, 12 * tau)
    np.testing.assert_allclose([t.metrics["advance_m"], t.metrics["tactical_diameter_m"]], [advance, abs(tactical)], rtol=1e-3)


def test_zigzag_offset(model, n_mmg, zigzag_mmg):
    """``offset_deg`` is added to every zigzag order (a test run about its measured neutral rudder angle,
    docs/guides/manoeuvring.md); 0 is the standard zigzag, to the last bit."""
    from rudderjax.manoeuvring.control import order_at

    man = mv.Manoeuvre.make_zigzag(0.2, 0.2, -1.0, n_mmg, offset=0.01)
    reversals = man.initial_reversals().at[0].set(2.0)
    np.testing.assert_allclose([order_at(man, 1.0, reversals), order_at(man, 3.0, reversals)], [-0.19, 0.21], atol=1e-12)
    same = mv.zigzag(model, 10.0, n=n_mmg, offset_deg=0.0, **mmg(model))
    assert same.metrics["overshoot_deg"] == zigzag_mmg.metrics["overshoot_deg"]
    shifted = mv.zigzag(model, 10.0, n=n_mmg, offset_deg=1.0, duration=60.0, **mmg(model))  # starboard first: -10 + 1
    np.testing.assert_allclose(np.rad2deg(shifted.trajectory.delta_order[1:5]), -9.0, atol=1e-9)


@pytest.fixture(scope="module")
def four_quadrant(model):
    """The four-quadrant model's standard manoeuvres on the 7 m KVLCC2 (one compiled program for all)."""
    n = float(mv.approach_rate(model))
    return {
        "n": n,
        "straight": mv.turning_circle(model, 0.0, n=n, duration=100.0),
        "zigzag": mv.zigzag(model, 10.0, n=n),
        "turning": mv.turning_circle(model, 35.0, n=n),
        "stop": mv.crash_stop(model, n=n),
    }


def test_straight_run_holds_the_approach_speed(model, four_quadrant):
    """Solved for the approach, the straight run keeps U0 to 1e-6 relative over 100 s, heading and drift 0."""
    tr = four_quadrant["straight"].trajectory
    assert tr.t[-1] >= 100.0 - 1e-9
    np.testing.assert_allclose(tr.u, float(model.U0), rtol=1e-6)
    assert np.max(np.abs(tr.psi)) < 1e-9 and np.max(np.abs(tr.v)) < 1e-9
    assert 0.9 * four_quadrant["n"] < float(mv.approach_rate(model, **mmg(model))) < 1.1 * four_quadrant["n"]


def test_four_quadrant_and_mmg_rudders_agree(model, n_mmg, four_quadrant, zigzag_mmg):
    """The KVLCC2's four-quadrant coefficients are derived from its MMG values: the two rudders give the same
    manoeuvres to about 0.5 deg and 1 % (what differs: the k_Hv(beta) table, the profile drag)."""
    z_mmg = zigzag_mmg.metrics["overshoot_deg"]
    np.testing.assert_allclose(four_quadrant["zigzag"].metrics["overshoot_deg"][:2], z_mmg[:2], atol=0.5)
    t_mmg = mv.turning_circle(model, 35.0, n=n_mmg, **mmg(model)).metrics
    for key in ("advance_m", "tactical_diameter_m"):
        np.testing.assert_allclose(four_quadrant["turning"].metrics[key], t_mmg[key], rtol=0.02)


def test_crash_stop_through_quadrant_2(model, four_quadrant):
    m = four_quadrant["stop"].metrics
    tr = four_quadrant["stop"].trajectory
    assert tr.n[-1] < 0 and 0 < m["time_to_stop_s"] < tr.t[-1]
    assert m["track_reach_m"] > 2 * float(model.L_pp) and abs(m["lateral_deviation_m"]) < 1e-6 * m["track_reach_m"]
    with pytest.raises(ValueError, match="quadrant 2"):
        mv.crash_stop(model, rudder=model.mmg_rudder)


def _mmg_run(model, man, n_steps=400):
    return mv.simulate(model, man, dt=model.time_scale / 100, n_steps=n_steps, save_every=4, **mmg(model))


def test_vmap_of_the_approach(model, n_mmg):
    """vmap over the approach speed equals the approach solved one speed at a time."""
    speeds = jnp.array([0.8, 1.179])
    batch = jax.vmap(lambda U: mv.approach_rate(model, U, **mmg(model)))(speeds)
    np.testing.assert_allclose(batch[1], n_mmg, rtol=1e-12)
    np.testing.assert_allclose(batch[0], float(mv.approach_rate(model, 0.8, **mmg(model))), rtol=1e-12)


def test_gradient_through_the_simulation(model, n_mmg):
    """d(heading at the end)/d(coefficient) through a zigzag (its reversal times included), reverse mode,
    equals a central difference (forward mode: the identification test)."""
    man = mv.Manoeuvre.make_zigzag(jnp.deg2rad(10.0), jnp.deg2rad(5.0), -1.0, n_mmg)

    def final_heading(theta):
        ship = eqx.tree_at(lambda m: (m.hull.N_r, m.interaction.a_H), model, (theta[0], theta[1]))
        return _mmg_run(ship, man, n_steps=240).psi[-1]

    theta = jnp.array([float(model.hull.N_r), float(model.interaction.a_H)])
    assert float(jnp.max(_mmg_run(model, man, n_steps=240).reversals[:1])) < 1e11  # a reversal is inside
    reverse = jax.grad(final_heading)(theta)
    h = 1e-6
    central = [(final_heading(theta.at[i].add(h)) - final_heading(theta.at[i].add(-h))) / (2 * h) for i in range(2)]
    np.testing.assert_allclose(reverse, central, rtol=1e-5)


def test_identification_recovers_and_predicts(model, n_mmg):
    """Identified on a 10/10 zigzag from perturbed coefficients, N_r and a_H are recovered and the model
    predicts the 20/20 zigzag it never saw."""
    dt, n_steps = model.time_scale / 100, 1200
    man10 = mv.Manoeuvre.make_zigzag(np.deg2rad(10.0), np.deg2rad(10.0), -1.0, n_mmg)
    measured = mv.simulate(model, man10, dt=dt, n_steps=n_steps, save_every=4, **mmg(model))
    start = eqx.tree_at(lambda m: (m.hull.N_r, m.interaction.a_H), model, (model.hull.N_r * 1.1, model.interaction.a_H * 0.9))
    fit = mv.identify(
        start,
        measured,
        man10,
        ["hull.N_r", "interaction.a_H"],
        dt=dt,
        n_steps=n_steps,
        save_every=4,
        adam_steps=25,
        lbfgs_steps=15,
        **mmg(model),
    )
    np.testing.assert_allclose([fit.values["hull.N_r"], fit.values["interaction.a_H"]], [-0.049, 0.312], rtol=1e-6)
    assert fit.loss < 1e-12 < fit.history[0]
    man20 = mv.Manoeuvre.make_zigzag(np.deg2rad(20.0), np.deg2rad(20.0), -1.0, n_mmg)

    def overshoots(ship):
        tr = mv.Trajectory(*(np.asarray(x) for x in mv.simulate(ship, man20, dt=dt, n_steps=n_steps, save_every=4, **mmg(ship))))
        return np.array(mv.zigzag_metrics(tr, check_deg=20.0, first="starboard")["overshoot_deg"][:2])

    truth = overshoots(model)
    assert np.max(np.abs(overshoots(start) - truth)) > 0.5
    np.testing.assert_allclose(overshoots(fit.ship), truth, atol=1e-4)


def test_replay_of_a_measured_run(model, zigzag_mmg):
    """Driven by the rudder angle and propeller rate of a run, the model reproduces the run."""
    z = zigzag_mmg.trajectory
    keep = z.t <= 40.0
    r = mv.replay(model, z.t[keep], np.rad2deg(z.delta[keep]), z.n[keep], **mmg(model)).trajectory
    np.testing.assert_allclose(np.interp(z.t[keep][-1], r.t, r.psi), z.psi[keep][-1], atol=np.deg2rad(0.05))


def test_data_files_are_what_their_headers_say(tmp_path):
    """The KVLCC2 open-water table is mmg_open_water(2.747, 0.0101, KCS table); its K_T table is the MMG
    polynomial; the KCS MMG propeller's K_T is a fit of the KP505 table; MMG files load as documented."""
    from rudderjax.io import read_numeric_csv, resolve_path

    table = read_numeric_csv(resolve_path("builtin:ships/kvlcc2_rudder_mmg.csv", None))
    a, CL, CD, cP = mv.mmg_open_water(2.747, 0.0101, "builtin:kcs_rudder_naca0018_ar18.csv")
    for got, want in zip((table["alpha_deg"], table["C_L"], table["C_D"], table["c_P"]), (a, CL, CD, cP)):
        np.testing.assert_allclose(got, want, atol=1e-5)
    small = np.abs(a) <= 40  # the MMG normal force f_alpha sin(alpha) itself
    np.testing.assert_allclose(
        (CL * np.cos(np.deg2rad(a)) + (CD - 0.0101) * np.sin(np.deg2rad(a)))[small],
        2.747 * np.sin(np.deg2rad(a[small])),
        atol=1e-12,
    )
    kt = read_numeric_csv(resolve_path("builtin:ships/kvlcc2_kt_mmg.csv", None))
    np.testing.assert_allclose(kt["KT"], 0.2931 - 0.2753 * kt["J"] - 0.1385 * kt["J"] ** 2, atol=1e-6)
    kp = read_numeric_csv(resolve_path("builtin:kcs-kp505-mmg/kp505_open_water_nmri_simman2008.csv", None))
    kcs = mv.load_manoeuvring_ship("kcs-full")
    keep = kp["J"] <= 1.0
    k2, k1, k0 = np.polyfit(kp["J"][keep], kp["KT"][keep], 2)
    np.testing.assert_allclose(
        [float(kcs.mmg_thrust.k_0), float(kcs.mmg_thrust.k_1), float(kcs.mmg_thrust.k_2)], [k0, k1, k2], atol=1e-4
    )
    assert isinstance(kcs.hull, mv.HullBetaR) and float(kcs.propeller.t_P) == pytest.approx(0.207)
    assert float(kcs.mmg_rudder.A_R) == pytest.approx(0.01823 * 230 * 10.8)
    full, small_ship = mv.load_manoeuvring_ship("kvlcc2"), mv.load_manoeuvring_ship("kvlcc2-model")
    assert float(full.mass.m) == pytest.approx(1025 * 312600) and float(full.propeller.x_P) == -0.48
    assert float(small_ship.max_rate) == pytest.approx(math.radians(15.69))


def test_loader_errors_name_the_file_and_key(tmp_path):
    good = (mv.ships._ships_dir() / "kvlcc2-mmg.toml").read_text()
    cases = {
        "missing": (good.replace("N_rrr = -0.013\n", ""), "hull.N_rrr"),
        "unknown": (good.replace("[hull]", "[hull]\nN_zz = 1.0"), "hull.N_zz"),
        "text": (good.replace("t_R = 0.387", 't_R = "x"'), "rudder.t_R"),
        "form": (good.replace('form = "v-r"', 'form = "polar"'), "hull.form"),
    }
    for name, (text, key) in cases.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        with pytest.raises(InputError, match=key):
            mv.load_manoeuvring_ship(f"{path}#kvlcc2")
    with pytest.raises(InputError, match="2 ships"):
        path.write_text(good)
        mv.load_manoeuvring_ship(path)
    with pytest.raises(InputError, match="no such MMG ship file"):
        mv.load_manoeuvring_ship("no-such-ship")


def test_cli_manoeuvre(tmp_path, capsys):
    from rudderjax.app.cli import main

    out = tmp_path / "turn"
    argv = ["manoeuvre", "--ship", "kvlcc2-model", "--case", "turning", "--rudder", "mmg", "--propeller", "mmg"]
    assert main([*argv, "--out", str(out)]) == 0
    result = json.loads((out / "result.json").read_text())
    for key in (
        "advance_m",
        "transfer_m",
        "tactical_diameter_m",
        "L_pp_m",
        "steady_speed_ratio",
        "steady_drift_deg",
        "time_to_90_s",
        "time_to_180_s",
        "approach_speed_m_s",
        "n_1_s",
    ):
        assert key in result
    assert {p.name for p in out.iterdir()} == {"result.json", "timeseries.csv", "track.png", "timeseries.png", "turning.png"}
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,x_m,y_m,psi_deg") and "delta_deg" in header
    assert main(["manoeuvre", "--case", "replay", "--out", str(tmp_path / "r")]) == 2
    assert "--input" in capsys.readouterr().err
    bad = tmp_path / "replay.csv"
    bad.write_text("t,delta_deg,n\n0,0,10\n1,x,10\n")
    assert (
        main(["manoeuvre", "--ship", "kvlcc2-model", "--case", "replay", "--input", str(bad), "--out", str(tmp_path / "r")]) == 2
    )
    assert "line 3" in capsys.readouterr().err
    assert main(["manoeuvre", "--case", "stop", "--rudder", "mmg", "--out", str(tmp_path / "s")]) == 2
    assert "quadrant 2" in capsys.readouterr().err


def test_steering_gear_in_the_loop():
    """The paper's Fig. 19a as a coupled run (KCS, 9 kn at 43 rpm, 10/2.5 zigzag): with 1000 kNm the gear
    moves the rudder as the servo does; with 30 kNm the water's torque F_Q (the rudder's own, at the ship's
    motion) is more than the gear can push against, the rudder lags, and the track changes. The rudder stays
    within the stops."""
    from rudderjax.steering import ship_gear

    kcs = mv.load_manoeuvring_ship("kcs-full")
    runs = {
        q: mv.zigzag(kcs, 10.0, 2.5, n=0.71667, steering="gear", gear=ship_gear(kcs.ship, Q_max=q * 1e3), duration=200.0)
        for q in (1000.0, 30.0)
    }
    strong, weak = runs[1000.0].trajectory, runs[30.0].trajectory
    assert np.max(np.abs(strong.F_Q)) > 30e3  # the water's torque exceeds the weak gear's
    assert np.max(np.abs(strong.delta)) == pytest.approx(math.radians(10.0), abs=math.radians(0.05))
    assert np.max(np.abs(np.rad2deg(strong.rate))) <= 65 / 28 + 1e-3
    lag = np.mean(np.abs(weak.delta - weak.delta_order)) - np.mean(np.abs(strong.delta - strong.delta_order))
    assert lag > math.radians(0.5)
    assert np.max(np.abs(np.interp(strong.t, weak.t, weak.y) - strong.y)) > 1.0
    assert np.max(np.abs(weak.delta)) <= float(ship_gear(kcs.ship).stop) + 1e-12


def test_the_rudder_and_the_thrust_are_objects(model):
    """A rudder or thrust model named by a string is refused; the MMG ones carry the data file's values and
    the four-quadrant rudder its X_R form (an unknown form is refused)."""
    with pytest.raises(TypeError, match="rudder must be"):
        mv.ship_forces(model, 1.0, 0.0, 0.0, 5.0, 0.1, rudder="mmg")
    with pytest.raises(TypeError, match="propeller must be"):
        mv.ship_forces(model, 1.0, 0.0, 0.0, 5.0, 0.1, propeller="mmg")
    with pytest.raises(ValueError, match="x_form must be one of"):
        mv.FourQuadrantRudder(x_form="net")
    assert mv.FourQuadrantRudder().name == "four-quadrant" and model.mmg_rudder.name == "mmg"
    # an MMG rudder value is fitted only where that rudder is simulated (else its gradient would be 0)
    man = mv.Manoeuvre.make_zigzag(0.1, 0.1, -1.0, 5.0)
    with pytest.raises(ValueError, match="mmg_rudder values are fitted only where they are simulated"):
        mv.identify(model, None, man, ["mmg_rudder.f_alpha"], dt=0.1, n_steps=4)
