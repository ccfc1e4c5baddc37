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


def test_cli_reports_bad_ship_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n')
    assert main(["forcemap", "--ship", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "rho" in err


def test_console_script_is_installed():
    out = subprocess.run([sys.executable, "-m", "rudderjax", "--help"], capture_output=True, text=True, check=True)
    assert "forcemap" in out.stdout
