"""Propeller curves: the B-series check values, (4.1) = the series' thrust, the jet/drag split and its forms, K_T(J) tables."""

import csv
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import rudderjax as rj
from rudderjax.inflow import longitudinal_inflow
from rudderjax.io import InputError, read_numeric_csv
from rudderjax.propeller import (
    curve_from_eps_table,
    curve_from_kt_table,
    drag_weight,
    load_thrust_curve,
    thrust,
    wageningen_ct_star,
    wageningen_curve,
    wageningen_series,
)


def _check_rows():
    path = resources.files("rudderjax") / "data" / "wageningen-b-4q" / "wageningen_b_4q_derived_check.csv"
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("row", _check_rows(), ids=lambda r: r["series"])
def test_fourier_series_reproduces_the_check_values(row):
    series, pd = row["series"].split(" P/D=")
    beta = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    ct = wageningen_ct_star(series, float(pd), beta)
    np.testing.assert_allclose(
        ct, [float(row[k]) for k in ("CTstar_beta0", "CTstar_beta90", "CTstar_beta180", "CTstar_beta270")], atol=6e-5
    )
    kt0 = ct[0] * np.pi / 8 * (0.7 * np.pi) ** 2  # K_T = C_T* pi/8 (J^2 + (0.7 pi)^2)
    assert kt0 == pytest.approx(float(row["KT_J0"]), abs=6e-5)


def test_all_fourteen_series_available():
    assert len(wageningen_series()) == 14


def test_jet_part_honours_the_papers_assumption():
    """C_T(+-90 deg) = 0 for the jet part; the total keeps the locked-propeller drag."""
    c = wageningen_curve("B5-75", 1.0)
    assert float(c(np.pi / 2)) == pytest.approx(0.0, abs=1e-12)
    assert float(c(-np.pi / 2)) == pytest.approx(0.0, abs=1e-12)
    assert float(c.total(np.pi / 2)) == pytest.approx(-0.8539, abs=1e-3)
    eps = np.deg2rad(np.arange(-180.0, 180.0, 0.5))
    np.testing.assert_allclose(np.asarray(c.total(eps)), wageningen_ct_star("B5-75", 1.0, eps), atol=1e-12)
    for e in (0.0, np.pi):  # unchanged at bollard pull
        assert float(c(e)) == pytest.approx(float(c.total(e)), abs=1e-12)


def test_thrust_4_1_equals_the_series_definition():
    """(4.1) with C_T = C_T* equals T = C_T* 1/2 rho V_r^2 (pi/4) D^2 of Roddy et al.; finite at n = 0."""
    c = wageningen_curve("B4-70", 1.0)
    rho, D = 1025.0, 7.9
    for u, n, w_T in [(5.0, 1.2, 0.3), (-2.0, 1.0, 0.0), (3.0, -1.1, 0.2), (4.0, 0.0, 0.3)]:
        V_A = (1 - w_T) * u
        beta = np.arctan2(V_A, 0.7 * np.pi * n * D)
        Vr2 = V_A**2 + (0.7 * np.pi * n * D) ** 2
        want = wageningen_ct_star("B4-70", 1.0, beta) * 0.5 * rho * Vr2 * np.pi / 4 * D**2
        assert float(thrust(c, u, n, rho=rho, D_P=D, w_T=w_T)) == pytest.approx(float(want), rel=1e-4)
        if n != 0:  # the printed form with tan(eps)
            printed = 0.7**2 / 8 * np.pi**3 * rho * n**2 * D**4 * float(c.total(beta)) * (1 + np.tan(beta) ** 2)
            assert float(thrust(c, u, n, rho=rho, D_P=D, w_T=w_T)) == pytest.approx(printed, rel=1e-10)


def test_kt_table_conversion_and_continuation():
    t = read_numeric_csv(resources.files("rudderjax") / "data" / "kcs-kp505-mmg" / "kp505_open_water_nmri_simman2008.csv")
    proxy = wageningen_curve("B5-75", 1.0)
    c = curve_from_kt_table(t["J"], t["KT"], proxy=proxy, name="kp505")
    # inside the table: 8 K_T / (pi (J^2 + (0.7 pi)^2)) at eps = atan(J / 0.7 pi)
    for J, KT in [(0.0, 0.5327), (0.5, 0.2895), (1.0, 0.0293)]:
        eps = np.arctan(J / (0.7 * np.pi))
        assert float(c.total(eps)) == pytest.approx(8 * KT / (np.pi * (J**2 + (0.7 * np.pi) ** 2)), abs=2e-4)
    # outside it: the proxy beyond the taper, continuous everywhere
    for e in (-90.0, -60.0, 90.0, 120.0, 180.0, -150.0):
        assert float(c.total(np.deg2rad(e))) == pytest.approx(float(proxy.total(np.deg2rad(e))), abs=1e-12)
    e = np.deg2rad(np.arange(-180.0, 180.0, 0.01))
    assert np.max(np.abs(np.diff(np.asarray(c.total(e))))) < 2e-3
    assert float(c(np.pi / 2)) == pytest.approx(0.0, abs=1e-12)


def test_user_eps_table_and_spec_errors(tmp_path):
    e = np.arange(-180.0, 181.0, 10.0)
    c = curve_from_eps_table(e, 0.2 * np.cos(np.deg2rad(e)))
    assert float(c(np.pi / 2)) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="cover"):
        curve_from_eps_table([0.0, 90.0], [0.2, 0.0])
    with pytest.raises(ValueError, match="no Wageningen"):
        load_thrust_curve("wageningen:B9-10:1.0")
    with pytest.raises(ValueError, match="malformed"):
        load_thrust_curve("wageningen:B5-75")
    p = tmp_path / "kt.csv"
    p.write_text("J,KT\n0,0.5\n0.5,0.3\n1.0,0.02\n")
    with pytest.raises(ValueError, match="proxy"):
        load_thrust_curve(str(p))
    assert load_thrust_curve("kt.csv", base_dir=tmp_path, proxy="wageningen:B5-75:1.0").name.startswith("kt.csv")


# ------------------------------------------------------------------ the n = 0 correction: its forms (issue 16)


def _kp505(drag):
    folder = resources.files("rudderjax") / "data" / "ships"
    return load_thrust_curve(
        "builtin:kcs-kp505-mmg/kp505_open_water_nmri_simman2008.csv", base_dir=folder, proxy="wageningen:B5-75:1.0", drag=drag
    )


@pytest.mark.parametrize("form", ["sin8", "window", "window:45", "none"])
def test_each_drag_form_splits_the_measured_curve(form):
    """The total is the measured curve whatever the form; the jet part is 0 at n = 0 (not for "none"),
    continuous, and the measured one in the working range: to 2e-4 of C_drag (sin8) or exactly (window)."""
    c = wageningen_curve("B5-75", 1.0, drag=form)
    e_deg = np.arange(-180.0, 180.0, 0.01)
    eps = np.deg2rad(e_deg)
    total, jet = np.asarray(c.total(eps)), np.asarray(c(eps))
    knots = np.deg2rad(np.arange(-180.0, 180.0, 0.5))  # the table's knots: the measured values there
    np.testing.assert_allclose(np.asarray(c.total(knots)), wageningen_ct_star("B5-75", 1.0, knots), atol=1e-12)
    at_rest = np.asarray(c(np.array([np.pi / 2, -np.pi / 2])))
    if form == "none":
        np.testing.assert_array_equal(jet, total)
        assert np.all(np.abs(at_rest) > 0.7)  # the measured drag: C_T(+-90 deg) = -0.85, +0.76
        return
    np.testing.assert_allclose(at_rest, 0.0, atol=1e-12)
    assert np.max(np.abs(np.diff(jet))) < 1e-3  # continuous: at most 1e-3 per 0.01 deg
    working = (np.abs(e_deg) <= 20.0) | (np.abs(e_deg) >= 160.0)
    drag = np.where(np.sin(eps) >= 0, float(c.drag_ahead), float(c.drag_astern))
    if form == "sin8":
        assert np.max(np.abs(jet - total)[working] / np.abs(drag[working])) < 2e-4
    else:
        width = 30.0 if form == "window" else 45.0
        outside = np.abs(np.abs(e_deg) - 90.0) >= width
        np.testing.assert_array_equal(jet[outside], total[outside])  # exactly the measured curve
        for edge in (90.0 - width, 90.0 + width, -90.0 + width, -90.0 - width):  # C^1: no kink at the edges
            w = np.asarray(drag_weight(np.deg2rad(edge + np.array([-0.01, 0.0, 0.01])), form))
            assert np.max(np.abs(np.diff(w))) / np.deg2rad(0.01) < 0.05  # a kink would have a slope of order 1


def test_drag_forms_in_the_inflow_and_the_ship_option(tmp_path):
    """u_R with each form over the circle at the force map's V_ref (KCS defaults, delta = 10 deg): within
    2e-4 of V_ref of the measured curve's u_R at |eps| < 20 deg; continuous through n = 0, where the
    limit (4.14) u_R = (1 - w_R) u holds, except with "none", where u_R jumps."""
    kcs = rj.load_ship("kcs")
    c = kcs.coefficients[1.0].lateral
    w_T_table = kcs.coefficients[1.0].w_T
    D = float(kcs.propeller.D_P)
    V = float(np.hypot(kcs.u_ref, 0.7 * np.pi * kcs.n_ref * D))
    es = np.deg2rad(np.concatenate([np.linspace(-180.0, 180.0, 3601), [90 - 1e-6, 90 + 1e-6, -90 + 1e-6, -90 - 1e-6]]))
    u, n = V * np.sin(es), V * np.cos(es) / (0.7 * np.pi * D)
    w_T = np.asarray(w_T_table(es))
    eps = np.arctan2((1 - w_T) * u, 0.7 * np.pi * n * D)
    common = dict(D_P=D, w_T=w_T, zeta=np.asarray(c.zeta(es)), K_m=float(c.K_m(np.deg2rad(10.0))), eta=float(c.eta))
    u_R = {
        f: np.asarray(longitudinal_inflow(u, n, C_T=np.asarray(_kp505(f)(eps)), uplift=np.asarray(c.uplift(es)), **common))
        for f in ("none", "sin8", "window")
    }
    working = np.abs(np.rad2deg(eps[:3601])) < 20.0
    for f in ("sin8", "window"):
        change = np.abs(u_R[f] - u_R["none"])[:3601]
        assert np.max(change[working]) < 2e-4 * V
        a, b, c_, d = u_R[f][3601:]
        assert abs(a - b) < 1e-5 * V and abs(c_ - d) < 1e-5 * V  # continuous through n = 0 at +-90 deg
        np.testing.assert_allclose([a, d], common["zeta"][3601:][[0, 3]] * (1 - w_T[3601:][[0, 3]]) * u[3601:][[0, 3]], rtol=1e-4)
    assert np.max(np.abs(u_R["window"] - u_R["none"])[:3601][working]) == 0.0
    a, b, c_, d = u_R["none"][3601:]
    assert abs(a - b) > 0.05 * V and abs(c_ - d) > 0.05 * V  # the measured curve's jump at n = 0
    text = (resources.files("rudderjax") / "data" / "ships" / "kcs.toml").read_text()
    proxy = 'C_T_proxy = "wageningen:B5-75:1.0"'
    p = tmp_path / "ship.toml"
    for form in ("window", "window:45", "none", "sin8"):
        p.write_text(text.replace(proxy, f'{proxy}\ndrag_correction = "{form}"'))
        assert rj.load_ship(p).propeller.C_T.drag == form
    for bad in ("sin9", "window:120", "window:x"):
        p.write_text(text.replace(proxy, f'{proxy}\ndrag_correction = "{bad}"'))
        with pytest.raises(InputError, match="propeller.drag_correction"):
            rj.load_ship(p)


_BEFORE = Path(__file__).parent / "data" / "thrust_curves_before_issue17.npz"


@pytest.mark.parametrize("ship", ["kcs", "kcs-full", "kvlcc2", "kvlcc2-model", "kvlcc2-hmri"])
def test_loaded_thrust_curves_are_those_of_the_jax_built_ones(ship):
    """Reading a ship builds its K_T(J) curve in NumPy (issue 17: no eager JAX at load); the curves are the ones
    the JAX evaluation of the proxy gave before (stored in tests/data, computed with that code), to 1e-12."""
    before = np.load(_BEFORE)
    key = {"kcs-full": "kcs", "kvlcc2-model": "kvlcc2"}.get(ship, ship)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        curve = rj.load_ship(ship).propeller.C_T
    assert isinstance(curve.jet.values, np.ndarray)
    np.testing.assert_allclose(np.asarray(curve.jet.knots), np.deg2rad(np.arange(-180.0, 180.0, 0.5)), rtol=0, atol=1e-15)
    np.testing.assert_allclose(curve.jet.values, before[f"{key}/jet"], rtol=0, atol=1e-12)
    np.testing.assert_allclose([float(curve.drag_ahead), float(curve.drag_astern)], before[f"{key}/drag"], rtol=0, atol=1e-12)


@pytest.mark.parametrize(("drag", "proxy_drag"), [("window", "none"), ("none", "sin8")])
def test_kt_table_curve_is_unchanged_for_other_forms(drag, proxy_drag):
    """The same for other forms of the n = 0 split, of the curve and of its proxy (whose total is what is used)."""
    before = np.load(_BEFORE)
    t = read_numeric_csv(resources.files("rudderjax") / "data" / "kcs-kp505-mmg" / "kp505_open_water_nmri_simman2008.csv")
    c = curve_from_kt_table(t["J"], t["KT"], proxy=wageningen_curve("B5-75", 1.0, drag=proxy_drag), name="kp505", drag=drag)
    key = f"kp505:{drag}:proxy-{proxy_drag}"
    np.testing.assert_allclose(c.jet.values, before[f"{key}/jet"], rtol=0, atol=1e-12)
    np.testing.assert_allclose([float(c.drag_ahead), float(c.drag_astern)], before[f"{key}/drag"], rtol=0, atol=1e-12)


def test_loading_a_ship_runs_no_jax():
    """Every number of a loaded ship is computed in NumPy: with implicit transfers to the device disallowed
    (each eager JAX operation on NumPy input is one) the ship still loads, and its total C_T in NumPy is the
    JAX one."""
    import jax

    with warnings.catch_warnings(), jax.transfer_guard("disallow"):
        warnings.simplefilter("ignore")
        for ship in ("kcs", "kvlcc2-hmri"):
            curve = rj.load_ship(ship).propeller.C_T
    eps = np.linspace(-7.0, 7.0, 301)
    np.testing.assert_allclose(curve.total(eps, xp=np), np.asarray(curve.total(eps)), rtol=0, atol=1e-13)
    np.testing.assert_allclose(curve(eps, xp=np), np.asarray(curve(eps)), rtol=0, atol=1e-13)
