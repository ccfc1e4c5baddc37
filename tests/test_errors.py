"""Every ordinary mistake: exit status 2, one line naming the culprit, no traceback, and --out untouched.

Each case is fed to the command line in-process (``rudderjax.app.cli.main``) on a tiny grid, or to a loader.
Most fail before anything is computed; "untouched" means: an --out that did not exist still does not, and
an existing --out holds exactly the files it held, with the same bytes.
"""

import codecs
import json

import numpy as np
import pytest

import rudderjax as rj
from rudderjax import save_coefficients
from rudderjax.app.cli import main
from rudderjax.campaign import CampaignWarning
from rudderjax.io import InputError, read_numeric_csv

SHIP = """name = "test-ship"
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
open_water = "builtin:kcs_rudder_naca0018_ar18.csv"

[reference]
u = 0.638
n = 5.2
"""

SCENARIO = "[order]\nt = [0.0, 2.0]\ndelta_deg = [0.0, 20.0]\n[run]\nduration = 10.0\ndt = 0.01\n"
SWEEP = 'kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = [-10.0, 10.0]\neps_star = [-90.0, 0.0, 90.0]\n'


@pytest.fixture(autouse=True)
def _no_compilation_cache(monkeypatch):
    monkeypatch.setenv("RUDDERJAX_NO_CACHE", "1")  # tests never write into the user's cache folder


def _snapshot(path):
    if not path.exists():
        return None
    if path.is_file():
        return path.read_bytes()
    return {str(p.relative_to(path)): (p.read_bytes() if p.is_file() else None) for p in sorted(path.rglob("*"))}


@pytest.fixture
def old_out(tmp_path):
    """An --out folder holding an earlier run's file."""
    out = tmp_path / "old_out"
    out.mkdir()
    (out / "report.md").write_text("an earlier run\n")
    return out


def _fails(capsys, argv, needle, out):
    """main(argv) exits 2 with one error line containing ``needle``, no traceback, and ``out`` unchanged."""
    before = _snapshot(out)
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error:" in line]
    assert len(errors) == 1, err
    assert "Traceback" not in err and needle in errors[0], err
    assert _snapshot(out) == before, f"{out} was changed"
    return errors[0]


def _coefficient_file(tmp_path, kcs, edit, name="c.json"):
    path = tmp_path / name
    save_coefficients(path, kcs.coefficients)
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    return path


# ----------------------------------------------------------------------------------------- forcemap


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--ukc", "-1"], "--ukc"),
        (["--ukc", "nan"], "--ukc"),
        (["--ukc", "0"], "--ukc"),
        (["--delta-step", "0"], "--delta-step"),
        (["--delta-step", "1_0"], "--delta-step"),
        (["--delta-max", "-5"], "--delta-max"),
        (["--eps-step", "1000"], "--eps-step"),
        (["--delta-step", "100"], "--delta-step"),
        (["--delta-step", "1e-6"], "--max-points"),
        (["--max-points", "0"], "--max-points"),
        (["--null", "bogus.thing"], "bogus.thing"),
        (["--torque-model", "9.9"], "--torque-model"),
        (["--format", "hdf5"], "--format"),
        (["--ship", "no-such-ship"], "no-such-ship"),
        (["--coefficients", "missing.json"], "missing.json"),
        (["--bogus-option"], "--bogus-option"),
    ],
)
def test_forcemap_option_mistakes(capsys, old_out, extra, needle):
    _fails(capsys, ["forcemap", "--out", old_out, "--delta-step", "10", "--eps-step", "30", *extra], needle, old_out)


def test_forcemap_out_mistakes(capsys, tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me\n")
    _fails(capsys, ["forcemap", "--out", ""], "--out", tmp_path / "nothing")
    _fails(capsys, ["forcemap", "--out", a_file], "not a folder", a_file)
    _fails(capsys, ["forcemap", "--out", a_file / "below"], "not a folder", a_file)


SHIP_MISTAKES = [
    (("[reference]", "[coefficients.mmg]\nepsilon = nan\n[reference]"), "coefficients.mmg.epsilon"),
    (("[reference]", "[coefficients.mmg]\nkappa = -5.0\n[reference]"), "coefficients.mmg.kappa"),
    (("[reference]", "[coefficients.mmg]\nl_R_prime = 0.5\n[reference]"), "coefficients.mmg.l_R_prime"),
    (("D_P = 0.150", "D_P = 1e300"), "propeller.D_P"),
    (("rho = 1000.0", "rho = 1.025"), "rho"),
    (("height = 0.188", "height = 188.0"), "rudder.height"),
    (("u = 0.638\nn = 5.2", "u = 0.0\nn = 0.0"), "reference"),
    (("u = 0.638", "u = inf"), "reference.u"),
]


@pytest.mark.parametrize("replace, needle", SHIP_MISTAKES)
def test_ship_file_mistakes(capsys, tmp_path, old_out, replace, needle):
    ship = tmp_path / "ship.toml"
    assert replace[0] in SHIP
    ship.write_text(SHIP.replace(*replace))
    line = _fails(capsys, ["forcemap", "--ship", ship, "--out", old_out], needle, old_out)
    assert str(ship) in line


@pytest.mark.parametrize(
    "encoding, needle", [("latin-1", "not UTF-8"), ("nul", "NUL bytes")], ids=["latin-1", "utf-16-without-bom"]
)
def test_ship_file_encodings(capsys, tmp_path, old_out, encoding, needle):
    ship = tmp_path / "ship.toml"
    text = SHIP.replace('name = "test-ship"', 'name = "schiff-\u00e9"')
    ship.write_bytes(text.encode("latin-1") if encoding == "latin-1" else text.encode("utf-16-le"))
    _fails(capsys, ["forcemap", "--ship", ship, "--out", old_out], needle, old_out)


def test_ship_files_in_utf16_or_with_a_bom_load(tmp_path):
    for name, data in (("bom.toml", codecs.BOM_UTF8 + SHIP.encode()), ("utf16.toml", SHIP.encode("utf-16"))):
        (tmp_path / name).write_bytes(data)
        assert rj.load_ship(tmp_path / name).name == "test-ship"


COEFFICIENT_MISTAKES = {
    "eta = 5": (lambda d: d["ukc"]["1"]["lateral"].update(eta=5.0), "ukc.1.lateral.eta"),
    "K_m < 0": (lambda d: d["ukc"]["1"]["lateral"]["K_m"].update(values=[-0.2]), "ukc.1.lateral.K_m"),
    "zeta < 0": (lambda d: d["ukc"]["0.5"]["longitudinal"]["zeta"]["values"].__setitem__(0, -1.0), "ukc.0.5.longitudinal.zeta"),
    "w_T = 5": (lambda d: d["ukc"]["1"]["w_T"]["values"].__setitem__(2, 5.0), "ukc.1.w_T"),
    "ukc -1": (lambda d: d["ukc"].update({"-1": d["ukc"]["1"]}), "ukc.-1"),
    "1 and 1.0000": (lambda d: d["ukc"].update({"1.0000": d["ukc"]["1"]}), "ukc.1.0000"),
    "version 99": (lambda d: d.update(version=99), "version"),
    "nan": (lambda d: d["ukc"]["1"]["lateral"].update(eta=float("nan")), "ukc.1.lateral.eta"),
}


@pytest.mark.parametrize("name", list(COEFFICIENT_MISTAKES))
def test_coefficient_file_mistakes(capsys, tmp_path, old_out, kcs, name):
    edit, needle = COEFFICIENT_MISTAKES[name]
    path = _coefficient_file(tmp_path, kcs, edit)
    line = _fails(capsys, ["forcemap", "--coefficients", path, "--out", old_out], needle, old_out)
    assert str(path) in line


def test_a_key_repeated_in_a_coefficient_file_is_an_error(tmp_path, kcs):
    path = _coefficient_file(tmp_path, kcs, lambda d: None)
    text = path.read_text().replace('"version": 1', '"version": 1, "version": 1', 1)
    path.write_text(text)
    with pytest.raises(InputError, match="'version' appears twice"):
        rj.load_coefficients(path)


# ----------------------------------------------------------------------------------------- campaign


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--ukc", "0"], "--ukc"),
        (["--ukc", "-1"], "--ukc"),
        (["--null", "bogus.thing"], "bogus.thing"),
        (["--seed", "-1"], "--seed"),
        (["--seed", "1.5"], "--seed"),
        (["--noise", "nan"], "--noise"),
        (["--noise", "-0.1"], "--noise"),
        (["--q4-oscillation", "nan"], "--q4-oscillation"),
        (["--size", "huge"], "--size"),
        (["--effect", "bogus"], "--effect bogus"),
        (["--effect", "jet_swirl=abc"], "--effect jet_swirl=abc"),
        (["--effect", "jet_swirl=inf"], "--effect jet_swirl=inf"),
        (["--effect-seed", "-2", "--effect", "jet_swirl"], "--effect-seed"),
        (["--torque-model", "9.9"], "--torque-model"),
        (["--torque-model", "2.9"], "torque.c_P_eps"),  # the default truth has c_P(eps*), which (2.9) does not read
    ],
)
def test_campaign_option_mistakes(capsys, tmp_path, extra, needle):
    out = tmp_path / "c.csv"
    _fails(capsys, ["campaign", "--size", "small", "--ukc", "1.0", "--out", out, *extra], needle, out)


def test_campaign_out_mistakes(capsys, tmp_path, old_out):
    real = tmp_path / "real_measurements.csv"
    real.write_text("test_id,ukc\nmine,1.0\n")
    _fails(capsys, ["campaign", "--size", "small", "--ukc", "1.0", "--out", real], "--force", real)
    _fails(capsys, ["campaign", "--size", "small", "--ukc", "1.0", "--out", old_out], "is a folder", old_out)
    _fails(capsys, ["campaign", "--size", "small", "--ukc", "1.0", "--out", ""], "--out", tmp_path / "nothing")


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--criterion", "Ds"], "--targets"),
        (["--targets", "lateral.K_m"], "--targets"),
        (["--cost", "bogus=2"], "--cost bogus=2"),
        (["--cost", "yaw=0"], "--cost yaw=0"),
        (["--budget", "0"], "--budget"),
        (["--budget", "31"], "exceeds the cost of every test of the small pool"),
        (["--max-runs", "2"], "--max-runs applies with --repeats only"),
        (["--repeats", "--max-runs", "0"], "--max-runs"),
        (["--repeats", "--max-runs", "2", "--budget", "61"], "allow more runs of a test"),
        (["--pool", "huge"], "--pool"),
        (["--prior", "missing.json"], "missing.json"),
        (["--noise-newtons", "0.1", "0", "0.1"], "--noise-newtons"),
        (["verify"], "--plan"),
    ],
    ids=lambda x: x if isinstance(x, str) else " ".join(x),
)
def test_plan_option_mistakes(capsys, old_out, extra, needle):
    _fails(capsys, ["plan", "--pool", "small", "--reference", "pool", "--budget", "5", "--out", old_out, *extra], needle, old_out)


def test_plan_needs_a_budget(capsys, old_out):
    _fails(capsys, ["plan", "--pool", "small", "--out", old_out], "--budget", old_out)


def test_campaign_plan_file_mistakes(capsys, tmp_path):
    out = tmp_path / "c.csv"
    _fails(capsys, ["campaign", "--plan", tmp_path / "missing.csv", "--out", out], "missing.csv", out)
    bad = tmp_path / "plan.csv"
    bad.write_text("ukc,test_type,speed_ratio,n_ratio,delta_deg,drift_deg,samples\n1.0,drift,0.7,1.0,,,36\n")
    _fails(capsys, ["campaign", "--plan", bad, "--out", out], "line 2: a drift test needs delta_deg", out)


def test_campaign_library_arguments_are_checked(kcs):
    for kwargs, needle in (
        ({"noise": float("nan")}, "noise"),
        ({"q4_oscillation": float("inf")}, "q4_oscillation"),
        ({"seed": -1}, "seed"),
        ({"ukc": (1.0, 0.0)}, "ukc"),
        ({"null": ("bogus",)}, "bogus"),
        ({"effects": ("bogus",)}, "unknown effect"),
        ({"effects": {"jet_swirl": float("nan")}}, "amplitude"),
        ({"torque_model": "9.9"}, "torque_model"),
        ({"torque_model": "5.12"}, "torque.c_P_eps"),
    ):
        with pytest.raises(ValueError, match=needle):
            rj.generate_campaign(kcs, size="small", **kwargs)


# ----------------------------------------------------------------------------------------- steer


@pytest.mark.parametrize(
    "scenario, needle",
    [
        (SCENARIO.replace("duration = 10.0", "duration = 1e9"), "run.duration"),
        (SCENARIO.replace("dt = 0.01", "dt = 0.0"), "run.dt"),
        (SCENARIO.replace("dt = 0.01", "dt = nan"), "run.dt"),
        (SCENARIO + "[colour]\nred = 1\n", "colour"),
    ],
)
def test_steer_scenario_mistakes(capsys, tmp_path, old_out, scenario, needle):
    path = tmp_path / "s.toml"
    path.write_text(scenario)
    _fails(capsys, ["steer", "--case", path, "--out", old_out], needle, old_out)


def test_steer_case_mistakes(capsys, tmp_path, old_out):
    _fails(capsys, ["steer", "--case", "bogus", "--out", old_out], "--case bogus", old_out)
    _fails(capsys, ["steer", "--case", tmp_path / "missing.toml", "--out", old_out], "missing.toml", old_out)
    latin = tmp_path / "latin.toml"
    latin.write_bytes(("# r\u00e9glage\n" + SCENARIO).encode("latin-1"))
    _fails(capsys, ["steer", "--case", latin, "--out", old_out], "not UTF-8", old_out)
    _fails(capsys, ["steer", "--case", "zigzag"], "--out", old_out)


# ----------------------------------------------------------------------------------------- sweep


@pytest.mark.parametrize(
    "text, needle",
    [
        (SWEEP.replace("delta = [-10.0, 10.0]", "delta = [-10.0, 10.0, -10.0]"), "axes.delta"),
        (SWEEP.replace("delta = [-10.0, 10.0]", "delta = [1e308, -1e308]"), "axes.delta"),
        (SWEEP.replace("delta = [-10.0, 10.0]", "delta = {start = -35, stop = 35, step = 1e-6}"), "--max-points"),
        (SWEEP.replace('ship = "kcs"', 'ship = "kcs"\nukc = [1.0, -0.5]'), "ukc"),
        (SWEEP + "gamma = 90.0\n", "axes.gamma"),
    ],
)
def test_sweep_file_mistakes(capsys, tmp_path, old_out, text, needle):
    path = tmp_path / "s.toml"
    path.write_text(text)
    _fails(capsys, ["sweep", path, "--out", old_out], needle, old_out)


def test_sweep_size_guard_and_missing_file(capsys, tmp_path, old_out):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    _fails(capsys, ["sweep", path, "--out", old_out, "--max-points", "5"], "--max-points", old_out)
    _fails(capsys, ["sweep", tmp_path / "none.toml", "--out", old_out], "not found", old_out)
    path.write_bytes(("# \u00e9\n" + SWEEP).encode("latin-1"))
    _fails(capsys, ["sweep", path, "--out", old_out], "not UTF-8", old_out)


@pytest.mark.parametrize("content", [b"garbage, not netCDF\n" * 50, "truncated"], ids=["garbage", "truncated"])
def test_resuming_into_a_bad_file_leaves_it_alone(capsys, tmp_path, content):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP + "[run]\nresume = true\n")
    out = tmp_path / "o"
    if content == "truncated":
        path.write_text(SWEEP)
        assert main(["sweep", str(path), "--out", str(out)]) == 0
        nc = out / "forcemap.nc"
        nc.write_bytes(nc.read_bytes()[:2000])
        path.write_text(SWEEP + "[run]\nresume = true\n")
    else:
        out.mkdir()
        (out / "forcemap.nc").write_bytes(content)
    capsys.readouterr()
    _fails(capsys, ["sweep", path, "--out", out], "cannot resume", out)


def test_interrupted_sweep_says_how_to_resume_and_resumes(capsys, tmp_path, monkeypatch):
    from rudderjax.forcemap import executor

    path = tmp_path / "s.toml"
    path.write_text(SWEEP + "[run]\nchunk_points = 2\n")
    out = tmp_path / "o"
    update = executor.Progress.update
    calls = []

    def interrupt(self, k):  # Ctrl-C after the second chunk
        calls.append(k)
        if len(calls) == 2:
            raise KeyboardInterrupt
        update(self, k)

    monkeypatch.setattr(executor.Progress, "update", interrupt)
    assert main(["sweep", str(path), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if line.startswith("rudderjax")]
    assert "Traceback" not in err and len(notes) == 1 and "interrupted" in notes[0] and "resume = true" in notes[0], err
    assert not (out / "forcemap.nc").exists()  # nothing half-written in --out itself
    monkeypatch.setattr(executor.Progress, "update", update)
    path.write_text(SWEEP + "[run]\nchunk_points = 2\nresume = true\n")
    assert main(["sweep", str(path), "--out", str(out)]) == 0
    fresh = rj.force_map(rj.load_ship("kcs"), delta=[-10.0, 10.0], eps_star=[-90.0, 0.0, 90.0], progress=False)
    import xarray as xr

    with xr.open_dataset(out / "forcemap.nc") as resumed:
        np.testing.assert_array_equal(resumed.F_Y.values, fresh.F_Y.values)
    assert sorted(p.name for p in out.iterdir()) == ["forcemap.nc", "forcemap_ukc100.png"]


def test_interrupted_command_leaves_out_as_it_was(capsys, tmp_path, old_out, monkeypatch):
    from rudderjax.app import forcemap_job

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(forcemap_job, "force_map_2d", interrupted)
    before = _snapshot(old_out)
    assert main(["forcemap", "--out", str(old_out), "--delta-step", "10", "--eps-step", "30"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "interrupted" in err and _snapshot(old_out) == before


# ----------------------------------------------------------------------------------------- loaders


HEADER = "test_id,test_type,sample,ukc,u,v,r,n,delta,F_X,F_Y,F_Q,T_P"
ROWS = ["a,straight,0,1.0,0.5,0,0,5,10,1.0,2.0,0.1,3.0", "a,straight,1,1.0,0.5,0,0,5,20,1.5,3.0,0.2,3.1"]


def _campaign(tmp_path, rows=ROWS, header=HEADER, sep=",", data=None):
    path = tmp_path / "camp.csv"
    if data is None:
        data = "\n".join([header, *rows]).replace(",", sep) + "\n"
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


@pytest.mark.parametrize(
    "rows, needle",
    [
        ([ROWS[0], ROWS[1].replace(",3.1", ",0")], None),  # T_P not all zero: fine
        ([r[: r.rindex(",")] + ",0" for r in ROWS], "'T_P'"),
        ([ROWS[0], ROWS[1].replace(",20,", ",1_0,")], "line 3, column 'delta'"),
        ([ROWS[0], ROWS[1].replace(",1.0,0.5,", ",0.5,0.5,")], "line 3, column 'ukc'"),
        ([ROWS[0], ROWS[1].replace(",20,", ",400,")], "line 3, column 'delta'"),
        ([ROWS[0], ROWS[1].replace("a,straight,1,", "a,straight,1.5,")], "line 3, column 'sample'"),
    ],
)
def test_campaign_loader_range_and_consistency(tmp_path, rows, needle):
    path = _campaign(tmp_path, rows)
    if needle is None:
        assert len(rj.load_campaign(path)) == 2
        return
    with pytest.raises(InputError) as e:
        rj.load_campaign(path)
    assert str(path) in str(e.value) and needle in str(e.value)


def test_campaign_encodings_and_delimiters_are_read(tmp_path):
    plain = rj.load_campaign(_campaign(tmp_path))
    text = "\n".join([HEADER, *ROWS]) + "\n"
    for data in (
        codecs.BOM_UTF8 + text.encode(),  # Excel "CSV UTF-8"
        text.encode("utf-16"),  # Excel "Unicode text"
        text.replace(",", ";").encode(),
        text.replace(",", "\t").encode(),
    ):
        c = rj.load_campaign(_campaign(tmp_path, data=data))
        np.testing.assert_array_equal(c.F_Y, plain.F_Y)
        assert c.test_id.tolist() == ["a", "a"]
    with pytest.raises(InputError, match="line 2: not UTF-8"):
        rj.load_campaign(_campaign(tmp_path, data=text.replace("a,straight", "\u00e9,straight", 1).encode("latin-1")))
    with pytest.raises(InputError, match="decimal comma"):
        read_numeric_csv(_campaign(tmp_path, data="x;y\n1,5;2\n"))


def test_a_quoted_line_break_keeps_the_line_numbers(tmp_path):
    rows = ['"a\nb",straight,0,1.0,0.5,0,0,5,10,1.0,2.0,0.1,3.0', "c,straight,1,1.0,0.5,0,0,5,x,1.5,3.0,0.2,3.1"]
    with pytest.raises(InputError, match="line 4, column 'delta'"):
        rj.load_campaign(_campaign(tmp_path, rows))


def test_rpm_looking_n_warns(tmp_path):
    rows = [r.replace(",0,0,5,", ",0,0,300,") for r in ROWS]
    with pytest.warns(CampaignWarning, match="rpm"):
        rj.load_campaign(_campaign(tmp_path, rows))
