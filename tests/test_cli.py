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
    assert ds.F_Y.attrs["units"] == "N" and ds.delta.attrs["units"] == "deg"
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
from rudderjax.app.cli import main
assert main(["forcemap", "--ship", "kcs", "--out", sys.argv[1], "--delta-step", "10", "--eps-step", "30"]) == 0
assert "matplotlib.pyplot" not in sys.modules, "the force-map job must not need pyplot (nor touch the backend)"
"""


def test_forcemap_job_plots_without_pyplot(tmp_path):
    subprocess.run([sys.executable, "-c", _NO_PYPLOT, str(tmp_path / "o")], check=True, capture_output=True)
    assert (tmp_path / "o" / "forcemap.png").stat().st_size > 10_000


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
