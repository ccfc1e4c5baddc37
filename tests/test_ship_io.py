"""Loading ships, coefficient files and tables: every missing or malformed key is named with its file."""

import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import rudderjax as rj
from rudderjax import load_coefficients, save_coefficients
from rudderjax.io import InputError, read_numeric_csv
from rudderjax.openwater import builtin_open_water_path, load_open_water

REQUIRED = {
    "": ["name", "rho", "L_pp", "B", "T"],
    "propeller": ["D_P", "C_T"],
    "rudder": ["A_R", "height", "chord", "open_water"],
}

VALID = """name = "test-ship"
rho = 1000.0
L_pp = 4.367
B = 0.611
T = 0.2051

[propeller]
D_P = 0.150
C_T = "wageningen:B5-75:1.0"

[rudder]
A_R = 0.0196
height = 0.188
chord = 0.1044
open_water = "ow.csv"
"""


@pytest.fixture
def ship_dir(tmp_path):
    shutil.copy(builtin_open_water_path(), tmp_path / "ow.csv")
    (tmp_path / "ship.toml").write_text(VALID)
    return tmp_path


def _without(text, section, key):
    out, current = [], ""
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("["):
            current = s.strip("[]")
        elif current == section and s.split("=")[0].strip() == key:
            continue
        out.append(line)
    return "\n".join(out) + "\n"


def test_valid_toml_loads(ship_dir):
    s = rj.load_ship(ship_dir / "ship.toml")
    assert s.name == "test-ship"
    assert float(s.coefficients[1.0].lateral.eta) == pytest.approx(0.150 / 0.188)
    f = rj.rudder_forces(s, u=0.5, v=0.0, r=0.0, n=5.0, delta=10.0)
    assert float(f.F_Y) > 0


@pytest.mark.parametrize("section,key", [(s, k) for s, ks in REQUIRED.items() for k in ks])
def test_every_missing_key_is_named(ship_dir, section, key):
    p = ship_dir / "ship.toml"
    p.write_text(_without(VALID, section, key))
    where = f"{section}.{key}" if section else key
    with pytest.raises(InputError) as e:
        rj.load_ship(p)
    assert str(p) in str(e.value) and where in str(e.value)


@pytest.mark.parametrize(
    "replace, needle",
    [
        (("rho = 1000.0", 'rho = "heavy"'), "rho"),
        (("rho = 1000.0", "rho = -1.0"), "rho"),
        (("L_pp = 4.367", "L_pp = true"), "L_pp"),
        (("D_P = 0.150", "D_P = 0"), "propeller.D_P"),
        (('C_T = "wageningen:B5-75:1.0"', 'C_T = "wageningen:B5-75"'), "propeller.C_T"),
        (('C_T = "wageningen:B5-75:1.0"', 'C_T = "missing.csv"'), "missing.csv"),
        (('open_water = "ow.csv"', 'open_water = "nope.csv"'), "nope.csv"),
        (('open_water = "ow.csv"', "open_water = 3"), "rudder.open_water"),
        (("T = 0.2051", "T = 0.2051\ncolour = 'red'"), "colour"),
        (("chord = 0.1044", "chord = 0.1044\nspan = 2"), "rudder.span"),
        (("B = 0.611", "B = 0.611\n[reference]\nu = 0.5"), "reference"),
        (("B = 0.611", "B = [0.611"), "not valid TOML"),
    ],
)
def test_malformed_values_are_named(ship_dir, replace, needle):
    p = ship_dir / "ship.toml"
    p.write_text(VALID.replace(*replace))
    with pytest.raises(InputError) as e:
        rj.load_ship(p)
    assert str(p) in str(e.value) and needle in str(e.value)


def test_builtin_ships_and_unknown_name():
    full = rj.load_ship("kcs-full")
    model = rj.load_ship("kcs")
    assert float(full.L_pp) / float(model.L_pp) == pytest.approx(52.667, rel=1e-3)
    with pytest.raises(InputError, match="built-in ships"):
        rj.load_ship("titanic")


def test_coefficient_file_roundtrip_and_use_from_toml(ship_dir, kcs):
    path = save_coefficients(ship_dir / "c.json", kcs.coefficients)
    back = load_coefficients(path)
    assert back.ukc == kcs.coefficients.ukc
    a = rj.rudder_forces(kcs, kcs.coefficients, u=0.4, v=0.05, r=0.01, n=-3.0, delta=20.0, ukc=0.5)
    b = rj.rudder_forces(kcs, back, u=0.4, v=0.05, r=0.01, n=-3.0, delta=20.0, ukc=0.5)
    for k in ("F_X", "F_Y", "F_Q"):
        assert float(getattr(a, k)) == pytest.approx(float(getattr(b, k)), rel=1e-12)
    p = ship_dir / "ship.toml"
    p.write_text(VALID + '\n[coefficients]\nfile = "c.json"\n')
    assert rj.load_ship(p).coefficients.ukc == (1.0, 0.5, 0.2, 0.1)


def test_coefficient_file_errors_name_file_and_key(tmp_path, kcs):
    import json

    good = json.loads(save_coefficients(tmp_path / "c.json", kcs.coefficients).read_text())
    cases = []
    d = json.loads(json.dumps(good))
    del d["ukc"]["1"]["lateral"]["eta"]
    cases.append((d, "ukc.1.lateral.eta"))  # noqa: E702
    d = json.loads(json.dumps(good))
    d["ukc"]["1"]["w_T"]["values"] = [0.1]
    cases.append((d, "ukc.1.w_T"))  # noqa: E702
    d = json.loads(json.dumps(good))
    d["ukc"]["1"]["lateral"]["eta"] = "high"
    cases.append((d, "ukc.1.lateral.eta"))  # noqa: E702
    d = json.loads(json.dumps(good))
    d["ukc"]["1"]["torque"]["extra"] = 1
    cases.append((d, "extra"))  # noqa: E702
    d = json.loads(json.dumps(good))
    d["format"] = "x"
    cases.append((d, "format"))  # noqa: E702
    for doc, needle in cases:
        p = tmp_path / "bad.json"
        p.write_text(json.dumps(doc))
        with pytest.raises(InputError) as e:
            load_coefficients(p)
        assert str(p) in str(e.value) and needle in str(e.value)
    p = tmp_path / "broken.json"
    p.write_text("{not json")
    with pytest.raises(InputError, match="line 1"):
        load_coefficients(p)


def test_csv_errors_name_file_line_and_column(tmp_path):
    p = tmp_path / "ow.csv"
    lines = Path(builtin_open_water_path()).read_text().splitlines()
    header_line = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    bad = list(lines)
    bad[header_line + 3] = bad[header_line + 3].replace(bad[header_line + 3].split(",")[2], "nan")
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError) as e:
        load_open_water(p)
    assert str(p) in str(e.value) and f"line {header_line + 4}" in str(e.value) and "'C_D'" in str(e.value)
    bad = list(lines)
    bad[header_line + 5] = bad[header_line + 5] + ",7"
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match=f"line {header_line + 6}"):
        load_open_water(p)
    p.write_text("alpha_deg,C_L,C_D\n0,0,0.01\n")
    with pytest.raises(InputError, match="c_P"):
        load_open_water(p)
    p.write_text("alpha_deg,C_L,C_D,c_P\n0,0,0.01,0\n10,0.5,0.05,0\n")
    with pytest.raises(InputError, match="whole circle"):
        load_open_water(p)
    p.write_text("")
    with pytest.raises(InputError, match="empty"):
        read_numeric_csv(p)
    p.write_text("a,b\n1,text\n")
    with pytest.raises(InputError, match=r"line 2, column 'b'"):
        read_numeric_csv(p)


def test_package_never_reads_shared():
    """The package ships its data: nothing under rudderjax/ refers to ../shared."""
    root = Path(str(resources.files("rudderjax")))
    for f in root.rglob("*.py"):
        assert "shared/" not in f.read_text(), f
    assert np.isfinite(float(rj.load_ship("kcs").propeller.C_T(0.0)))


def test_suspicious_ship_values_warn_with_the_key(ship_dir):
    p = ship_dir / "ship.toml"
    with pytest.warns(UserWarning, match=r"no \[reference\]") as record:
        s = rj.load_ship(p)  # VALID has no [reference]: the KCS approach condition scaled, and said so
    assert float(s.u_ref) == pytest.approx(0.1 * np.sqrt(9.81 * 4.367)) and float(s.n_ref) == pytest.approx(float(s.u_ref) / 0.12)
    assert str(p) in str(record[0].message)
    p.write_text(VALID.replace("A_R = 0.0196", "A_R = 196.0e-2"))
    with pytest.warns(UserWarning, match="rudder.A_R"):
        rj.load_ship(p)
    # tables with wide gaps are interpolated across them: a warning names the key and the gap
    (ship_dir / "gap_ow.csv").write_text(
        "alpha_deg,C_L,C_D,c_P\n-180,0,0.05,0.5\n-170,0.3,0.2,0.4\n0,0,0.01,0.25\n10,0.8,0.03,0.25\n170,-0.3,0.2,0.4\n180,0,0.05,0.5\n"
    )
    (ship_dir / "gap_ct.csv").write_text("eps_deg,C_T\n-180,-0.4\n-90,-0.05\n0,0.6\n150,-0.3\n180,-0.4\n")
    p.write_text(VALID.replace('"ow.csv"', '"gap_ow.csv"').replace('"wageningen:B5-75:1.0"', '"gap_ct.csv"'))
    with pytest.warns(UserWarning) as record:
        rj.load_ship(p)
    messages = " ".join(str(w.message) for w in record)
    assert "'rudder.open_water'" in messages and "between -170 and 0 deg" in messages
    assert "'propeller.C_T'" in messages and "between 0 and 150 deg" in messages
