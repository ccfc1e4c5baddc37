"""Propeller curves: the B-series check values, (4.1) = the series' thrust, the jet/drag split, K_T(J) tables."""

import csv
from importlib import resources

import numpy as np
import pytest

from rudderjax.io import read_numeric_csv
from rudderjax.propeller import (
    curve_from_eps_table,
    curve_from_kt_table,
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
