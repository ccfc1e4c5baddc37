"""Campaign files: the loader rejects every malformed file with file, row and column; the generator."""

import csv
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rudderjax as rj
from rudderjax.app.cli import main
from rudderjax.campaign import CampaignWarning, load_campaign, write_campaign
from rudderjax.io import InputError
from rudderjax.synthetic import captive_programme, generate_campaign, with_null

HEADER = ["test_id", "test_type", "sample", "ukc", "u", "v", "r", "n", "delta", "F_X", "F_Y", "F_Q", "T_P", "operator"]
GOOD = [
    ["s1", "straight", "0", "1.0", "0.6", "0.0", "0.0", "5.0", "10.0", "-0.2", "1.9", "-0.02", "5.1", "ab"],
    ["s1", "straight", "1", "1.0", "0.6", "0.0", "0.0", "5.0", "20.0", "-0.6", "2.9", "-0.03", "5.1", "ab"],
    ["b1", "bollard", "0", "0.5", "0.0", "0.0", "0.0", "-5.0", "-15.0", "0.1", "-0.4", "", "-4.9", "cd"],
]


def write(path, header=HEADER, rows=GOOD):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def test_good_file_loads_with_counts_and_extra_columns(tmp_path):
    c = load_campaign(write(tmp_path / "c.csv"))
    assert len(c) == 3 and list(c.test_id) == ["s1", "s1", "b1"]
    assert c.counts()["F_Q"] == {"used": 2, "not_measured": 1}
    assert np.isnan(c.F_Q[2]) and c.F_Y[2] == -0.4
    assert list(c.extra) == ["operator"] and c.extra["operator"][2] == "cd"
    assert list(c.lines) == [2, 3, 4]


def _replace(rows, i, column, value):
    rows = [list(r) for r in rows]
    rows[i][HEADER.index(column)] = value
    return rows


@pytest.mark.parametrize(
    "rows_fn, header, line, column",
    [
        (lambda: _replace(GOOD, 1, "u", "fast"), HEADER, 3, "u"),
        (lambda: _replace(GOOD, 0, "F_Y", "nan"), HEADER, 2, "F_Y"),
        (lambda: _replace(GOOD, 2, "n", "NaN"), HEADER, 4, "n"),
        (lambda: _replace(GOOD, 2, "delta", ""), HEADER, 4, "delta"),
        (lambda: _replace(GOOD, 1, "F_X", "1.2 N"), HEADER, 3, "F_X"),
        (lambda: _replace(GOOD, 2, "ukc", "0"), HEADER, 4, "ukc"),
        (lambda: _replace(GOOD, 0, "ukc", "20"), HEADER, 2, "ukc"),
        (lambda: _replace(GOOD, 1, "sample", "0"), HEADER, 3, "test_id"),
        (lambda: _replace(GOOD, 1, "test_id", ""), HEADER, 3, "test_id"),
        (lambda: _replace(GOOD, 0, "T_P", "inf"), HEADER, 2, "T_P"),
    ],
)
def test_malformed_cells_name_file_row_and_column(tmp_path, rows_fn, header, line, column):
    p = write(tmp_path / "bad.csv", header, rows_fn())
    with pytest.raises(InputError) as e:
        load_campaign(p)
    msg = str(e.value)
    assert str(p) in msg and f"line {line}" in msg and f"'{column}'" in msg, msg


def test_missing_required_column(tmp_path):
    header = [h for h in HEADER if h != "F_Q"]
    rows = [[c for h, c in zip(HEADER, r) if h != "F_Q"] for r in GOOD]
    with pytest.raises(InputError, match="missing required column.*F_Q"):
        load_campaign(write(tmp_path / "c.csv", header, rows))


def test_empty_files(tmp_path):
    p = tmp_path / "empty.csv"
    p.write_text("")
    with pytest.raises(InputError, match="empty file"):
        load_campaign(p)
    with pytest.raises(InputError, match="no data rows"):
        load_campaign(write(tmp_path / "header_only.csv", HEADER, []))


def test_duplicated_rows_without_sample_column(tmp_path):
    header = [h for h in HEADER if h != "sample"]
    rows = [[c for h, c in zip(HEADER, r) if h != "sample"] for r in GOOD]
    rows.append(rows[0])
    with pytest.raises(InputError, match=r"line 5.*duplicated row.*first at line 2"):
        load_campaign(write(tmp_path / "c.csv", header, rows))


def test_all_zero_force_column_is_an_error(tmp_path):
    rows = [_replace([r], 0, "F_X", "0.0")[0] for r in GOOD]
    with pytest.raises(InputError, match=r"column 'F_X': every measured value is exactly 0"):
        load_campaign(write(tmp_path / "c.csv", rows=rows))


def test_radian_looking_delta_warns_with_file_and_column(tmp_path):
    rows = [_replace([r], 0, "delta", d)[0] for r, d in zip(GOOD, ("0.17", "0.35", "-0.26"))]
    p = write(tmp_path / "c.csv", rows=rows)
    with pytest.warns(CampaignWarning, match=r"column 'delta'.*radians") as w:
        load_campaign(p)
    assert str(p) in str(w[0].message)


def test_a_whole_force_column_may_be_empty(tmp_path):
    rows = [_replace([r], 0, "F_Q", "")[0] for r in GOOD]
    c = load_campaign(write(tmp_path / "c.csv", rows=rows))
    assert c.counts()["F_Q"] == {"used": 0, "not_measured": 3}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    row=st.integers(0, len(GOOD) - 1),
    column=st.sampled_from(["ukc", "u", "v", "r", "n", "delta", "F_X", "F_Y", "F_Q", "T_P", "sample"]),
    junk=st.sampled_from(["nan", "NaN", "inf", "-inf", "abc", "1,5", "1.2.3", "--1", "0x", "one"]),
)
def test_random_corruptions_are_named(tmp_path, row, column, junk):
    p = write(tmp_path / "h.csv", rows=_replace(GOOD, row, column, junk))
    with pytest.raises(InputError) as e:
        load_campaign(p)
    msg = str(e.value)
    assert str(p) in msg and f"line {row + 2}" in msg and f"'{column}'" in msg, msg


def test_generator_round_trip_and_physics(kcs, tmp_path):
    assert len(captive_programme(kcs, "paper")) > 400  # sec. 3: more than 400 captive tests per water depth
    c = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0, 0.2))
    back = load_campaign(write_campaign(tmp_path / "c.csv", c))
    for k in ("u", "v", "r", "n", "delta", "F_X", "F_Y", "F_Q", "T_P", "ukc"):
        np.testing.assert_array_equal(getattr(back, k), getattr(c, k))
    assert set(c.test_type) == {"bollard", "straight", "drift", "yaw", "drift_yaw", "rudder_sweep"}
    q = np.array(
        [((u >= 0) and (n >= 0), (u >= 0) and (n < 0), (u < 0) and (n <= 0), (u < 0) and (n > 0)) for u, n in zip(c.u, c.n)]
    )
    assert q.any(axis=0).all()  # all four quadrants
    beta = np.rad2deg(np.arctan2(-c.v, c.u))
    assert beta.min() < -140 and beta.max() >= 150  # full drift range (30-deg steps in the small programme)
    # noise-free forces are the model's
    i = 37
    f = rj.rudder_forces(kcs, u=c.u[i], v=c.v[i], r=c.r[i], n=c.n[i], delta=c.delta[i], ukc=float(c.ukc[i]))
    assert c.F_Y[i] == pytest.approx(float(f.F_Y), rel=1e-12)


def test_generator_noise_is_seeded_and_stated(kcs):
    a = generate_campaign(kcs, size="small", noise=0.02, seed=3, ukc=(1.0,))
    b = generate_campaign(kcs, size="small", noise=0.02, seed=3, ukc=(1.0,))
    clean = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,))
    np.testing.assert_array_equal(a.F_Y, b.F_Y)
    for k in ("F_X", "F_Y", "F_Q", "T_P"):
        resid = getattr(a, k) - getattr(clean, k)
        rms = np.sqrt(np.mean(getattr(clean, k) ** 2))
        assert np.std(resid) == pytest.approx(0.02 * rms, rel=0.15)


def test_null_effects_and_q4_oscillations(kcs):
    base = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,))
    off = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,), null=("lateral.uplift",))
    q4 = (base.u < 0) & (base.n > 0)
    changed = off.F_Y != base.F_Y
    assert changed.any() and not changed[~q4].any()  # the uplift acts in quadrant 4 only
    osc = generate_campaign(kcs, size="small", noise=0.0, ukc=(1.0,), q4_oscillation=0.05)
    d = osc.F_Y != base.F_Y
    assert d[q4].mean() > 0.9 and not d[~q4].any()
    c = with_null(kcs, kcs.coefficients[1.0], ["torque.c_P_eps", "lateral.k_Hv"])
    assert float(c.torque.c_P_eps(0.3)) == 0.0 and len(c.lateral.k_Hv.knots) == 1
    with pytest.raises(ValueError, match="unknown coefficient"):
        with_null(kcs, kcs.coefficients[1.0], ["lateral.nope"])


def test_campaign_cli(tmp_path):
    out = tmp_path / "c.csv"
    assert main(["campaign", "--ship", "kcs", "--out", str(out), "--size", "small", "--ukc", "1.0", "--seed", "1"]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = load_campaign(out)
    assert len(c) > 300 and c.T_P is not None


def test_hidden_effects_change_only_their_components(kcs):
    """An effect added to the truth (generate_campaign(effects=...)) changes the forces it acts on, and
    nothing else: the jet swirl only F_X (and the torque through nothing: F_Q follows F_Y), c_P(eps*)
    only F_Q; a random shape (effect_seed) differs from the nominal one; --effect on the CLI does the same."""
    kw = dict(size="small", noise=0.0, seed=1, ukc=(1.0,))
    base = generate_campaign(kcs, **kw)
    swirl = generate_campaign(kcs, effects={"jet_swirl": 1.0}, **kw)
    assert np.max(np.abs(swirl.F_X - base.F_X)) > 1e-3 * np.max(np.abs(base.F_X))
    assert np.array_equal(swirl.F_Y, base.F_Y) and np.array_equal(swirl.F_Q, base.F_Q) and np.array_equal(swirl.T_P, base.T_P)
    cp = generate_campaign(kcs, effects=["cp_loading"], **kw)
    assert np.array_equal(cp.F_X, base.F_X) and np.array_equal(cp.F_Y, base.F_Y)
    assert np.max(np.abs(cp.F_Q - base.F_Q)) > 1e-3 * np.max(np.abs(base.F_Q))
    random_cp = generate_campaign(kcs, effects=[("cp_loading", 1.0)], effect_seed=4, **kw)
    assert not np.allclose(random_cp.F_Q, cp.F_Q)
    # null first, then the effect: hiding the uplift and adding it back as the library's effect
    back = generate_campaign(kcs, null=["lateral.uplift"], effects={"vortex_ring_uplift": 1.0}, **kw)
    plain = generate_campaign(kcs, null=["lateral.uplift"], **kw)
    assert not np.allclose(back.F_Y, plain.F_Y)


def test_torque_model_of_a_campaign_reads_every_table_of_its_truth(kcs, tmp_path):
    """The campaign's torque model must read every non-zero torque table of the truth (issue: a truth with
    F_Q(eps*) was silently ignored under (5.3)); with the ignored tables nulled, (2.9) is F_Q = c_P,ow c F_Y."""
    kw = dict(size="small", noise=0.0, seed=1, ukc=(1.0,))
    with pytest.raises(ValueError, match="torque.c_P_eps.*5.3, combined"):
        generate_campaign(kcs, torque_model="2.9", **kw)
    c29 = generate_campaign(kcs, torque_model="2.9", null=["torque.c_P_eps", "torque.F_Q_beta", "torque.F_Q_gamma"], **kw)
    c53 = generate_campaign(kcs, torque_model="5.3", null=["torque.c_P_eps", "torque.F_Q_beta", "torque.F_Q_gamma"], **kw)
    np.testing.assert_allclose(c29.F_Q, c53.F_Q, rtol=1e-12, atol=1e-12)  # (5.3) with its tables null is (2.9)
    with pytest.raises(ValueError, match="torque model 5.3 does not read it"):
        generate_campaign(kcs, torque_model="5.3", effects={"torque_propulsion": 1.0}, **kw)
    both = generate_campaign(kcs, torque_model="combined", effects={"torque_propulsion": 1.0}, **kw)
    base = generate_campaign(kcs, **kw)
    assert np.array_equal(both.F_Y, base.F_Y) and not np.allclose(both.F_Q, base.F_Q)
    out = tmp_path / "c.csv"
    argv = ["campaign", "--out", str(out), "--size", "small", "--ukc", "1.0", "--seed", "1", "--noise", "0"]
    assert main([*argv, "--effect", "jet_swirl=2", "--torque-model", "combined"]) == 0
    c = load_campaign(out)
    np.testing.assert_allclose(
        c.F_X, generate_campaign(kcs, effects={"jet_swirl": 2.0}, torque_model="combined", **kw).F_X, rtol=1e-6, atol=1e-9
    )


def _rudder_header(header=HEADER):
    return [{"F_X": "F_T", "F_Y": "F_N"}.get(h, h) for h in header]


def test_rudder_axes_columns_load_as_the_gauge_measured_them(tmp_path):
    """F_T, F_N instead of F_X, F_Y: the samples in rudder axes, the rows the fit compares the measured
    pair, the ship-axis columns empty; written back with the same columns."""
    c = load_campaign(write(tmp_path / "r.csv", header=_rudder_header()))
    assert list(c.frame) == ["rudder"] * 3 and c.row_names == ("F_T", "F_N", "F_Q")
    assert np.all(np.isnan(c.F_X)) and c.F_T[1] == -0.6 and c.F_N[2] == -0.4
    np.testing.assert_array_equal(c.rows()[1], c.F_N)
    assert set(c.counts()) == {"F_T", "F_N", "F_Q"}
    np.testing.assert_allclose(c.frame_angle(), np.deg2rad(c.delta))
    back = load_campaign(write_campaign(tmp_path / "back.csv", c))
    assert list(back.frame) == ["rudder"] * 3 and np.array_equal(back.F_T, c.F_T, equal_nan=True)


def test_a_file_with_both_frames_takes_each_tests_pair(tmp_path):
    """All four columns: each test fills one pair; a row with both, a test with both and half a pair in the
    header are errors naming the line and the column."""
    header = HEADER[:11] + ["F_T", "F_N"] + HEADER[11:]
    rows = [r[:11] + ["", ""] + r[11:] for r in GOOD]
    rows[2] = rows[2][:9] + ["", "", "0.1", "-0.4"] + rows[2][13:]  # the bollard test in rudder axes
    c = load_campaign(write(tmp_path / "both.csv", header=header, rows=rows))
    assert list(c.frame) == ["ship", "ship", "rudder"] and c.row_names == ("F_X|F_T", "F_Y|F_N", "F_Q")
    assert set(c.counts()) == {"F_X", "F_Y", "F_T", "F_N", "F_Q"} and c.counts()["F_T"]["used"] == 1
    bad = [list(r) for r in rows]
    bad[0][11] = "0.3"  # F_T beside F_X in one row
    with pytest.raises(InputError, match=r"line 2, column 'F_T': the row has both"):
        load_campaign(write(tmp_path / "b1.csv", header=header, rows=bad))
    bad = [list(r) for r in rows]
    bad[1] = bad[1][:9] + ["", "", "-0.6", "2.9"] + bad[1][13:]  # test s1: ship axes, then rudder axes
    with pytest.raises(InputError, match=r"line 3, column 'F_T': test 's1' is measured in rudder axes here"):
        load_campaign(write(tmp_path / "b2.csv", header=header, rows=bad))
    half = [h for h in header if h != "F_N"]
    with pytest.raises(InputError, match=r"F_X, F_Y \(ship axes\) or F_T, F_N .*only \['F_T'\]"):
        load_campaign(write(tmp_path / "b3.csv", header=half, rows=[r[:12] + r[13:] for r in rows]))


def test_the_two_frames_turn_into_one_another(kcs):
    """to_rudder_frame inverts to_ship_frame; at delta = 0 they agree; at 90 deg F_T = F_Y; the model's
    forces turned are what the fit compares with a rudder-axis sample (the residuals' frame)."""
    from rudderjax.calibration.residuals import measured_frame
    from rudderjax.campaign import reframed, to_rudder_frame, to_ship_frame

    rng = np.random.default_rng(2)
    d, X, Y = rng.uniform(-180, 180, 50), rng.normal(size=50), rng.normal(size=50)
    T, N = to_rudder_frame(d, X, Y)
    np.testing.assert_allclose(to_ship_frame(d, T, N), (X, Y), atol=1e-12)
    np.testing.assert_allclose(np.hypot(T, N), np.hypot(X, Y), atol=1e-12)  # a rotation
    assert to_rudder_frame(0.0, 1.0, 2.0) == (1.0, 2.0)
    np.testing.assert_allclose(to_rudder_frame(90.0, 1.0, 2.0), (2.0, -1.0), atol=1e-15)
    camp = generate_campaign(kcs, size="small", noise=0.0, seed=1, ukc=(1.0,))
    turned = reframed(camp, "rudder")
    np.testing.assert_allclose(reframed(turned, "ship").rows(), camp.rows(), atol=1e-12)
    F = np.stack([camp.F_X, camp.F_Y, camp.F_Q])
    pts = np.stack([camp.u, camp.v, camp.r, camp.n, np.deg2rad(camp.delta), turned.frame_angle()])
    np.testing.assert_allclose(np.asarray(measured_frame(F, pts)), turned.rows(), atol=1e-12)
