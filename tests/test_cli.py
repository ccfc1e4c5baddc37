"""The main job end to end: `rudderjax forcemap --ship kcs --out DIR` writes a readable netCDF and PNG."""

import json
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import rudderjax as rj
from rudderjax.app.cli import main


def test_forcemap_cli_end_to_end(tmp_path, kcs):
    out = tmp_path / "fm"
    rc = main(["forcemap", "--ship", "kcs", "--out", str(out), "--delta-step", "5", "--eps-step", "10"])
    assert rc == 0
    png = out / "forcemap.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ds = xr.open_dataset(out / "forcemap.nc")
    assert set(ds.data_vars) >= {"F_X", "F_Y", "F_Q", "u_R", "alpha"}
    assert ds.F_Y.dims == ("delta", "eps_star") and ds.F_Y.shape == (15, 37)
    assert ds.F_Y.attrs["units"] == "N" and ds.delta.attrs["units"] == "degree"
    assert ds.attrs["ship"] == "kcs" and ds.attrs["rudderjax_version"] == rj.__version__
    json.loads(ds.attrs["coefficients_json"])
    # the file's numbers are the model's numbers at the file's own (u, n, delta)
    i, j = 11, 7
    f = rj.rudder_forces(kcs, u=float(ds.u[j]), v=0.0, r=0.0, n=float(ds.n[j]), delta=float(ds.delta[i]))
    assert float(ds.F_Y[i, j]) == pytest.approx(float(f.F_Y), rel=1e-12)
    assert float(ds.F_Q[i, j]) == pytest.approx(float(f.F_Q), rel=1e-12)
    # symmetric rudder, beta = gamma = 0: F_Y is odd in delta only for symmetric tables; F_X finite
    assert np.all(np.isfinite(ds.F_X.values))
    ds.close()


def test_the_main_map_is_the_force_map_at_beta_gamma_zero(kcs):
    from rudderjax.app.forcemap_job import force_map_2d
    from rudderjax.forcemap import force_map

    delta, eps = [-20.0, 0.0, 35.0], [-170.0, -90.0, 0.0, 45.0, 180.0]
    two = force_map_2d(kcs, delta=delta, eps_star=eps, ukc=0.5, torque_model="5.12")
    full = force_map(kcs, delta=delta, eps_star=eps, beta=[0.0, 30.0], gamma=[0.0, 10.0], ukc=[0.5], torque_model="5.12")
    assert two.F_Y.dims == ("delta", "eps_star") and two.attrs["ukc"] == 0.5 and two.attrs["beta_deg"] == 0.0
    assert "v" not in two and "u" in two.coords
    for k in ("F_X", "F_Y", "F_Q", "u_R", "alpha"):
        np.testing.assert_array_equal(two[k].values, full[k].sel(ukc=0.5, beta=0.0, gamma=0.0).values)


_NO_PYPLOT = r"""
import sys
import rudderjax
assert not {"jax", "rudderjax.model", "rudderjax.calibration"} & set(sys.modules), "import rudderjax loads lazily"
from rudderjax.app.cli import main
assert main(["forcemap", "--ship", "kcs", "--out", sys.argv[1], "--delta-step", "10", "--eps-step", "30"]) == 0
assert "matplotlib.pyplot" not in sys.modules, "the force-map job must not need pyplot (nor touch the backend)"
assert "dask.array" not in sys.modules, "a netCDF force map must not import dask.array"
assert not {"rudderjax.calibration", "rudderjax.steering", "rudderjax.discovery"} & set(sys.modules)
"""


def test_forcemap_job_plots_without_pyplot(tmp_path):
    # and imports only what it needs: no pyplot, no dask, none of the packages the map does not use
    out = subprocess.run([sys.executable, "-c", _NO_PYPLOT, str(tmp_path / "o")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "o" / "forcemap.png").stat().st_size > 10_000


def test_public_api_is_the_documented_one():
    """``rudderjax.__all__`` is docs/api.md's ``rj.NAME`` list and more: every name loads, lazily, as the
    object of the module that defines it, and every one is named in docs/api.md."""
    import importlib
    import re
    from pathlib import Path

    api = (Path(__file__).resolve().parents[1] / "docs" / "api.md").read_text()
    documented = set(re.findall(r"\brj\.([A-Za-z_]\w*)", api))
    assert documented <= set(rj.__all__), sorted(documented - set(rj.__all__))
    for name in rj.__all__:
        value = getattr(rj, name)
        if getattr(value, "__name__", None) == f"rudderjax.{name}":  # a submodule
            assert value is importlib.import_module(f"rudderjax.{name}")
            assert f"rudderjax.{name}" in api or f"import {name}" in api, name
        else:
            home = getattr(value, "__module__", None)  # a function or class: the module that defines it has it
            if isinstance(home, str) and home.startswith("rudderjax."):
                assert getattr(importlib.import_module(home), name) is value, name
            assert re.search(rf"`(rj\.)?{name}\b", api), f"{name} is public but not in docs/api.md"
    from rudderjax import Ship, manoeuvring, studies  # a name, a submodule in the list, one not in it

    assert Ship is rj.ship.Ship and manoeuvring.__name__ == "rudderjax.manoeuvring" and studies is rj.studies
    assert {"force_map", "fit_campaign", "steering"} <= set(dir(rj))
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        rj.no_such_name  # noqa: B018


def test_defer_dask_keeps_xarray_answers(tmp_path):
    pytest.importorskip("dask")
    script = r"""
import sys
import numpy as np
from rudderjax.app.startup import defer_dask
assert defer_dask()
import xarray as xr
ds = xr.Dataset({"a": (("x",), np.arange(3.0))})
assert "dask.array" not in sys.modules
import dask.array as da
m = xr.Variable(("x",), da.ma.masked_array(da.ones(4, chunks=2), mask=[0, 1, 0, 0]))
assert np.isnan(m.values[1]) and type(m.data) is da.Array  # xarray's own handling once dask is there
assert xr.Dataset({"b": (("x",), da.ones(4, chunks=2))}).chunks == {"x": (2, 2)}
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]


def test_defer_distributed_keeps_xarray_answers(tmp_path):
    """A netCDF write no longer imports distributed; the scheduler xarray sees is the one it saw before,
    with and without a configured scheduler, and once distributed is imported."""
    pytest.importorskip("distributed")
    script = r"""
import sys
import numpy as np
from rudderjax.app.startup import defer_distributed
assert defer_distributed() and not defer_distributed()
import dask
import xarray as xr
from xarray.backends import locks, writers
assert locks.get_dask_scheduler is writers.get_dask_scheduler
xr.Dataset({"a": (("x",), np.arange(3.0))}).to_netcdf(sys.argv[1])
assert np.array_equal(xr.load_dataset(sys.argv[1]).a.values, np.arange(3.0))
assert "distributed" not in sys.modules
answers = [locks.get_dask_scheduler()]
with dask.config.set(scheduler="processes"):
    answers.append(locks.get_dask_scheduler())
with dask.config.set(scheduler="threads"):
    answers.append(locks.get_dask_scheduler())
own = locks.get_dask_scheduler.deferred  # xarray's own function: imports distributed
assert answers[0] == own() == "threaded", answers
with dask.config.set(scheduler="processes"):
    assert answers[1] == own() == "multiprocessing", answers
with dask.config.set(scheduler="threads"):
    assert answers[2] == own(), answers
assert "distributed" in sys.modules and locks.get_dask_scheduler() == own()
"""
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path / "a.nc")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]


def test_plot_functions_return_figures(kcs, tmp_path):
    from matplotlib.figure import Figure

    from rudderjax.app.forcemap_job import force_map_2d
    from rudderjax.app.plots import new_figure, plot_force_map, plot_sweep, save_figure
    from rudderjax.forcemap import force_map

    assert isinstance(plot_force_map(force_map_2d(kcs, delta=[-10.0, 10.0], eps_star=[-90.0, 0.0, 90.0])), Figure)
    figs = plot_sweep(force_map(kcs, delta=[-10.0, 10.0], eps_star=[-90.0, 90.0], ukc=[1.0, 0.2], progress=False))
    assert list(figs) == [1.0, 0.2] and all(isinstance(f, Figure) for f in figs.values())
    fig, axes = new_figure(2, 3, figsize=(6, 4), squeeze=False)
    assert isinstance(fig, Figure) and axes.shape == (2, 3)
    assert save_figure(fig, tmp_path / "f.png", dpi=50).read_bytes()[:4] == b"\x89PNG"


def test_cli_reports_bad_ship_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n')
    assert main(["forcemap", "--ship", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "rho" in err


def test_console_script_is_installed():
    out = subprocess.run([sys.executable, "-m", "rudderjax", "--help"], capture_output=True, text=True, check=True)
    assert "forcemap" in out.stdout


@pytest.fixture
def no_cache(monkeypatch):
    monkeypatch.setenv("RUDDERJAX_NO_CACHE", "1")  # tests never write into the user's cache folder


def test_forcemap_files_follow_cf_and_open_alone(tmp_path, kcs, no_cache):
    out = tmp_path / "fm"
    argv = ["forcemap", "--out", str(out), "--delta-step", "10", "--eps-step", "30", "--nondimensional"]
    argv += ["--null", "torque.c_P_eps"]
    assert main(argv) == 0
    with xr.open_dataset(out / "forcemap.nc") as ds:
        a = ds.attrs
        assert a["Conventions"] == "CF-1.10" and "rudderjax forcemap" in a["history"] and "rudderjax" in a["source"]
        assert "Delefortrie" in a["references"] and "institution" not in a  # left to the user
        assert a["ship_D_P_m"] == float(kcs.propeller.D_P) and a["ship_chord_m"] == float(kcs.rudder.chord)
        assert a["null_coefficients"] == "torque.c_P_eps"
        assert all(ds[k].attrs["units"] == "degree" for k in ("delta", "eps_star", "alpha", "beta_R", "eps_star_paper"))
        assert {"u", "n"} <= set(ds.coords) and "chunk_done" not in ds.variables
        q = 0.5 * a["ship_rho_kg_m3"] * a["ship_A_R_m2"] * a["V_ref_m_s"] ** 2
        np.testing.assert_allclose(ds.C_Y.values, ds.F_Y.values / q, rtol=1e-15)
        np.testing.assert_allclose(ds.C_Q.values, ds.F_Q.values / (q * a["ship_chord_m"]), rtol=1e-15)
        # --null torque.c_P_eps: the torque is the plain (5.3) one without the loading term
        null = rj.synthetic.with_null(kcs, kcs.coefficients, ["torque.c_P_eps"])
        f = rj.rudder_forces(kcs, null, u=float(ds.u[2]), v=0.0, r=0.0, n=float(ds.n[2]), delta=float(ds.delta[1]))
        assert float(ds.F_Q[1, 2]) == pytest.approx(float(f.F_Q), rel=1e-12)
    # a second run into the same folder replaces the files whole
    assert main(argv[:-2]) == 0
    with xr.open_dataset(out / "forcemap.nc") as ds:
        assert "null_coefficients" not in ds.attrs and "C_Y" in ds
    assert sorted(p.name for p in out.iterdir()) == ["forcemap.nc", "forcemap.png"]


def test_zarr_outputs_read_chunk_by_chunk(tmp_path, kcs, no_cache):
    pytest.importorskip("zarr")
    pytest.importorskip("dask")
    assert main(["forcemap", "--out", str(tmp_path / "z"), "--delta-step", "10", "--eps-step", "30", "--format", "zarr"]) == 0
    with xr.open_zarr(tmp_path / "z" / "forcemap.zarr") as ds:
        assert ds.attrs["Conventions"] == "CF-1.10" and ds.F_Y.dims == ("delta", "eps_star")
    from rudderjax.forcemap import force_map

    axes = dict(delta=[-20.0, 0.0, 20.0], eps_star=np.arange(-180.0, 181.0, 30.0), beta=[0.0, 45.0])
    streamed = force_map(kcs, **axes, chunk_points=20, out=tmp_path / "m.zarr", progress=False)
    memory = force_map(kcs, **axes, progress=False)
    assert streamed.F_Y.chunks is not None  # dask-backed, one dask chunk per stored chunk
    np.testing.assert_array_equal(streamed.F_Y.values, memory.F_Y.values)
    assert "chunk_done" not in streamed.variables and {"u", "v", "r", "n"} <= set(streamed.coords)


def test_help_states_every_option_once(capsys):
    import re

    for command in ("forcemap", "sweep", "steer", "campaign", "fit", "discover"):
        assert main([command, "--help"]) == 0
        text = capsys.readouterr().out
        assert "default: None" not in text and not re.search(r"\(default[^)]*\)\s*\(default", text), command
        options = text.split("options:")[1]
        blocks = re.split(r"\n  (?=-)", options)[1:]
        for block in blocks:
            flag, _, help_text = block.partition("  ")
            assert help_text.strip() or "\n" in block.strip(), f"{command} {flag.split()[0]} has no help"
    assert main(["steer", "--help"]) == 0
    assert "Steering scenario file" in capsys.readouterr().out


def test_compilation_cache_folder(monkeypatch, tmp_path):
    from rudderjax.app.compilation_cache import cache_dir

    monkeypatch.delenv("RUDDERJAX_NO_CACHE", raising=False)
    monkeypatch.setenv("RUDDERJAX_CACHE_DIR", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    monkeypatch.delenv("RUDDERJAX_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert cache_dir() == tmp_path / "xdg" / "rudderjax" / "jax"
    monkeypatch.setenv("RUDDERJAX_NO_CACHE", "1")
    assert cache_dir() is None
