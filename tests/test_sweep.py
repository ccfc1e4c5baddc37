"""Force maps and sweeps: grid = pointwise model, chunked = unchunked = threaded, 2 devices = 1, errors and resume,
studies, Jacobians, sweep files."""

import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

import rudderjax as rj
from rudderjax.app.cli import main
from rudderjax.forcemap import force_map
from rudderjax.forcemap.grid import grid_points, reference_speed
from rudderjax.io import InputError
from rudderjax.parameters import parameters, refine_tables
from rudderjax.sensitivity import jacobian_map
from rudderjax.studies import fig7, inflow_factor_4_20, km_bollard_study, km_from_bollard_pull

AXES = dict(
    delta=np.arange(-35.0, 36.0, 7.0),
    eps_star=np.arange(-180.0, 181.0, 15.0),
    beta=np.arange(-180.0, 181.0, 45.0),
    gamma=[-20.0, 0.0, 30.0],
)


OUTPUTS_ALL = ("F_X", "F_Y", "F_Q", "u_R", "v_R", "alpha", "beta_R")


@pytest.fixture(scope="module")
def grid(kcs):
    return force_map(kcs, **AXES, ukc=[1.0, 0.5], progress=False)


def test_grid_equals_pointwise_model(kcs, grid, rng):
    assert grid.F_Y.dims == ("ukc", "delta", "eps_star", "beta", "gamma")
    for _ in range(25):
        i = [rng.integers(s) for s in grid.F_Y.shape]
        pt = grid.isel(ukc=i[0], delta=i[1], eps_star=i[2], beta=i[3], gamma=i[4])
        f = rj.rudder_forces(
            kcs, u=float(pt.u), v=float(pt.v), r=float(pt.r), n=float(pt.n), delta=float(pt.delta), ukc=float(pt.ukc)
        )
        for k in ("F_X", "F_Y", "F_Q", "u_R", "v_R"):
            assert float(pt[k]) == pytest.approx(float(getattr(f, k)), rel=1e-12, abs=1e-13)
        # the grid's angles are the paper's wherever the ship moves forward along its course
        if np.sin(np.deg2rad(float(pt.eps_star))) > 1e-9:
            assert np.cos(np.deg2rad(float(pt.beta_paper - pt.beta))) == pytest.approx(1.0)
        if float(pt.u) > 1e-9:
            assert float(pt.gamma_paper) == pytest.approx(float(pt.gamma))


def test_grid_covers_each_state_twice_consistently(grid):
    """(eps*, beta) and (-eps*, beta + 180) are the same operating point: identical forces."""
    a = grid.sel(eps_star=60.0, beta=45.0)
    b = grid.sel(eps_star=-60.0, beta=-135.0)
    for k in ("F_X", "F_Y", "F_Q"):
        np.testing.assert_allclose(a[k].values[..., 1], b[k].values[..., 1], rtol=1e-12, atol=1e-14)  # gamma = 0


def test_chunked_equals_unchunked_and_streaming(kcs, grid, tmp_path):
    small = force_map(kcs, **AXES, ukc=[1.0, 0.5], chunk_points=37, progress=False)
    streamed = force_map(kcs, **AXES, ukc=[1.0, 0.5], chunk_points=100, out=tmp_path / "m.nc", progress=False)
    for k in ("F_X", "F_Y", "F_Q", "alpha"):
        np.testing.assert_array_equal(small[k].values, grid[k].values)
        np.testing.assert_array_equal(streamed[k].values, grid[k].values)
    for k in ("u", "v", "r", "n", "eps_star_paper", "beta_paper"):
        np.testing.assert_array_equal(streamed[k].values, grid[k].values)
    attrs = streamed.attrs
    assert attrs["ship"] == "kcs" and attrs["rudderjax_version"] == rj.__version__ and "coefficients_json" in attrs
    assert streamed.F_Y.attrs["units"] == "N" and streamed.delta.attrs["units"] == "degree"
    streamed.close()


@pytest.mark.parametrize("torque_model", ["2.9", "5.3", "5.12", "combined"])
def test_staged_model_equals_the_single_program(kcs, rng, torque_model):
    """evaluate_staged (three compiled stages) and evaluate_grid (the force-map engine) = evaluate, all quadrants."""
    m = 4000
    u = rng.uniform(-3, 3, m) * (rng.random(m) > 0.05)  # some u = 0 and n = 0 points
    n = rng.uniform(-4, 4, m) * (rng.random(m) > 0.05)
    v, r, d = rng.uniform(-2, 2, m), rng.uniform(-0.05, 0.05, m), np.deg2rad(rng.uniform(-180, 180, m))
    c = kcs.coefficients[0.5]
    one = rj.evaluate(kcs, c, u, v, r, n, d, torque_model=torque_model)
    staged = rj.evaluate_staged(kcs, c, u, v, r, n, d, torque_model=torque_model)
    for a, b in zip(jax.tree_util.tree_leaves(one), jax.tree_util.tree_leaves(staged)):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-13, atol=1e-12)
    # the model cut at the inflow velocities (the calibration differentiates the two parts apart)
    from rudderjax.model import model_forces, model_inflow

    p, vel = model_inflow(kcs, c, *(jnp.asarray(x) for x in (u, v, r, n, d)))
    cut = model_forces(kcs, c, p, vel, torque_model)
    for a, b in zip(jax.tree_util.tree_leaves(one), jax.tree_util.tree_leaves(cut)):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-13, atol=1e-12)
    # the grid engine: every (rudder angle, operating point) pair, kinematics once per point
    dd = np.deg2rad(np.array([-35.0, -3.0, 0.0, 20.0, 170.0]))
    grid = rj.evaluate_grid(kcs, c, u, v, r, n, dd, torque_model=torque_model)
    pairs = rj.evaluate(kcs, c, u[None], v[None], r[None], n[None], dd[:, None], torque_model=torque_model)
    for a, b in zip(jax.tree_util.tree_leaves(pairs), jax.tree_util.tree_leaves(grid)):
        np.testing.assert_allclose(np.broadcast_to(np.asarray(b), np.shape(a)), np.asarray(a), rtol=1e-13, atol=1e-12)
    # plain lists are accepted like arrays
    listed = rj.evaluate_grid(kcs, c, *(x[:5].tolist() for x in (u, v, r, n)), dd.tolist(), torque_model=torque_model)
    np.testing.assert_allclose(np.asarray(listed.F_Y), np.asarray(grid.F_Y)[:, :5], rtol=1e-13, atol=1e-9)


def test_map_does_not_depend_on_the_number_of_worker_threads(kcs, grid, tmp_path):
    # 675 points per delta (25 eps* x 9 beta x 3 gamma): 1400 points make slabs of 2 deltas and a
    # last one of 1 (padded), 200 points slabs inside the eps* axis
    for workers, chunk in ((1, 1400), (3, 1400), (3, 200)):
        m = force_map(kcs, **AXES, ukc=[1.0, 0.5], chunk_points=chunk, workers=workers, progress=False)
        for k in OUTPUTS_ALL:
            np.testing.assert_array_equal(m[k].values, grid[k].values)
    streamed = force_map(kcs, **AXES, ukc=[1.0, 0.5], chunk_points=1400, workers=2, out=tmp_path / "w.nc", progress=False)
    for k in OUTPUTS_ALL:
        np.testing.assert_array_equal(streamed[k].values, grid[k].values)
    streamed.close()


def test_an_error_in_a_chunk_stops_the_run_in_grid_order():
    """The executor: results reach the sink in order, an error cancels the chunks not started, the sink is closed."""
    from rudderjax.forcemap.executor import Progress, run_chunks

    class Chunk:
        def __init__(self, i):
            self.index, self.points = i, 10

    class Sink:
        def __init__(self):
            self.written, self.closed = [], False

        def done(self, chunk):
            return chunk.index == 1  # already held (a resumed file): skipped

        def write(self, chunk, result):
            self.written.append(result)

        def close(self):
            self.closed = True

    computed = []

    def compute(chunk):
        computed.append(chunk.index)
        if chunk.index == 4:
            raise RuntimeError("chunk failed")
        return chunk.index

    sink, seen = Sink(), []
    with pytest.raises(RuntimeError, match="chunk failed"):
        run_chunks([Chunk(i) for i in range(40)], compute, sink, workers=2, progress=Progress(400, lambda d, t: seen.append(d)))
    assert sink.written == [0, 2, 3] and sink.closed
    assert 1 not in computed and len(computed) < 40  # the rest was cancelled
    assert seen == [10, 20, 30, 40]


def test_resume_after_interruption(kcs, grid, tmp_path):
    path = tmp_path / "r.nc"
    seen = []

    def interrupt(done, total):  # a progress callback that stops the map after the fifth chunk
        seen.append((done, total))
        if len(seen) == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        force_map(kcs, **AXES, ukc=[1.0, 0.5], chunk_points=100, out=path, progress=interrupt)
    assert seen[-1][1] == grid.F_Y.size and [d for d, _ in seen] == sorted(d for d, _ in seen)
    with xr.open_dataset(path) as partial, xr.open_dataset(path, group="resume") as book:
        assert "chunk_done" not in partial.variables  # the bookkeeping is kept apart from the data
        assert book.chunk_done.values.sum() == 5 and np.isnan(partial.F_Y.values).any()
    resumed = force_map(kcs, **AXES, ukc=[1.0, 0.5], chunk_points=100, out=path, resume=True, progress=False)
    np.testing.assert_array_equal(resumed.F_Y.values, grid.F_Y.values)
    resumed.close()
    with pytest.raises(ValueError, match="cannot resume"):
        force_map(kcs, delta=[0.0], eps_star=[0.0, 10.0], out=path, resume=True, progress=False)
    with pytest.raises(ValueError, match="cannot resume"):  # another chunk layout maps chunks to other slabs
        force_map(kcs, **AXES, ukc=[1.0, 0.5], chunk_points=50, out=path, resume=True, progress=False)


def test_bad_axes_and_outputs_are_refused(kcs):
    with pytest.raises(ValueError, match="gamma"):
        force_map(kcs, delta=0.0, eps_star=0.0, gamma=90.0)
    with pytest.raises(ValueError, match="eps_star"):
        force_map(kcs, delta=0.0, eps_star=[0.0, np.nan])
    with pytest.raises(ValueError, match="unknown outputs"):
        force_map(kcs, delta=0.0, eps_star=0.0, outputs=("F_Z",))
    one = force_map(kcs, delta=0.0, eps_star=0.0, outputs=("F_Q",), progress=False)
    assert list(one.data_vars) == ["F_Q"] and one.F_Q.shape == (1, 1, 1, 1, 1)


_TWO_DEVICES = r"""
import jax, json, numpy as np
jax.config.update("jax_enable_x64", True)
assert len(jax.devices()) == 2, jax.devices()
import rudderjax as rj
from rudderjax.forcemap import force_map
kw = dict(delta=np.arange(-35, 36, 7.0), eps_star=np.arange(-180, 181, 15.0), beta=[0.0, 45.0], chunk_points=64)
ds = force_map(rj.load_ship("kcs"), **kw, progress=False)
print(json.dumps(ds.F_Y.values.ravel().tolist()))
"""


def test_two_host_devices_equal_one(kcs):
    env = {**__import__("os").environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    out = subprocess.run([sys.executable, "-c", _TWO_DEVICES], capture_output=True, text=True, env=env, check=True)
    two = np.array(json.loads(out.stdout.strip().splitlines()[-1]))
    one = force_map(
        kcs,
        delta=np.arange(-35, 36, 7.0),
        eps_star=np.arange(-180, 181, 15.0),
        beta=[0.0, 45.0],
        chunk_points=64,
        progress=False,
    )
    np.testing.assert_allclose(two, one.F_Y.values.ravel(), rtol=1e-14, atol=1e-15)


def test_fig7_factor_is_4_20_and_zeta_free_at_bollard_pull(kcs):
    ds = fig7(kcs, eps_star_deg=[0.0, 10.0, 30.0], zeta=np.linspace(0.3, 1.8, 16))
    c = kcs.coefficients[1.0]
    K, eta = float(c.lateral.K_m(0.0)), float(c.lateral.eta)
    for e in (10.0, 30.0):
        eps = np.deg2rad(float(ds.eps.sel(eps_star=e)))
        C_T = float(kcs.propeller.C_T(eps))
        s = np.sin(eps)
        z = ds.zeta.values
        direct = z * np.sqrt(eta * ((1 - K / z) * s + K / z * np.sqrt(s * s + C_T)) ** 2 + (1 - eta) * s * s)
        np.testing.assert_allclose(ds.factor.sel(eps_star=e).values, direct, rtol=1e-12)
    bollard = ds.factor.sel(eps_star=0.0).values
    np.testing.assert_allclose(bollard, bollard[0], rtol=1e-13)  # zeta has no effect, (4.15)
    slope = lambda e: np.ptp(ds.factor.sel(eps_star=e).values)  # noqa: E731
    assert slope(30.0) > slope(10.0) > 1e3 * np.ptp(bollard)  # sensitivity grows with eps*
    # and the factor is u_R / V_P of the full model
    u, n = 0.5, 4.0
    f = rj.rudder_forces(kcs, u=u, v=0.0, r=0.0, n=n, delta=0.0)
    w_T = float(c.w_T(f.eps_star))
    V_P = np.hypot((1 - w_T) * u, 0.7 * np.pi * n * float(kcs.propeller.D_P))
    fac = inflow_factor_4_20(float(c.lateral.zeta(f.eps_star)), float(f.eps), K_m=K, eta=eta, C_T=float(kcs.propeller.C_T(f.eps)))
    assert float(fac) * V_P == pytest.approx(float(f.u_R), rel=1e-12)


def test_km_back_computed_at_bollard_pull_recovers_the_table(kcs):
    c = kcs.coefficients[1.0]
    knots = np.deg2rad(np.arange(-180.0, 180.0, 10.0))
    km = rj.Table(knots=knots, values=0.6 - 0.15 * np.abs(np.sin(knots)))
    lat = rj.InflowCoefficients(**{**c.lateral.__dict__, "K_m": km})
    cc = rj.Coefficients(w_T=c.w_T, longitudinal=c.longitudinal, lateral=lat, torque=c.torque)
    ds = km_bollard_study(kcs, cc, delta_deg=np.arange(-35.0, 36.0, 2.5), n=[4.0, 8.0, -6.0])
    ok = np.isfinite(ds.K_m_back.values)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(ds.K_m_back.values[ok], np.broadcast_to(ds.K_m_table.values[:, None], ok.shape)[ok], rtol=1e-10)


def test_km_from_bollard_pull_is_numpy_and_reads_the_tables_as_jax_does(kcs):
    """The inversion (4.17) evaluates C_L(delta) and C_T(0 or 180 deg) in NumPy (no eager JAX programs: it runs with
    implicit transfers to the device disallowed) and gives what the JAX tables give."""
    ds = km_bollard_study(kcs, delta_deg=np.arange(-35.0, 36.0, 5.0), n=[3.0, 9.0, -6.0])
    d, n = ds.delta.values[:, None], ds.n.values[None, :]
    eta = float(kcs.coefficients[1.0].lateral.eta)
    with jax.transfer_guard("disallow"):
        got = km_from_bollard_pull(ds.F_Y.values, d, n, ship=kcs, eta=eta)
    C_L = np.asarray(kcs.rudder.open_water.C_L(jnp.deg2rad(d)))
    C_T = np.abs(np.asarray(kcs.propeller.C_T(jnp.where(n >= 0, 0.0, jnp.pi))))
    assert C_T.shape == n.shape and np.all(C_T > 0)
    u_R = np.sqrt(np.abs(ds.F_Y.values / (0.5 * float(kcs.rho) * float(kcs.rudder.A_R) * C_L)))
    jet = np.sign(ds.F_Y.values / C_L) * u_R / (0.7 * np.pi * n * float(kcs.propeller.D_P) * np.sqrt(eta * C_T))
    want = np.where(n >= 0, jet, 1.0 - jet)
    ok = np.isfinite(got)
    assert ok.mean() > 0.8 and np.array_equal(ok, np.isfinite(want) & (jet > 0))
    np.testing.assert_allclose(got[ok], want[ok], rtol=1e-13)


def test_jacobian_maps_equal_finite_differences(kcs, rng):
    ds = jacobian_map(kcs, delta=np.arange(-30.0, 31.0, 10.0), eps_star=np.arange(-170.0, 171.0, 20.0), beta=[0.0, 30.0])
    c = refine_tables(kcs.coefficients[1.0])
    theta, index, rebuild = parameters(c)
    names = index.names
    assert list(ds.param.values) == names
    for _ in range(12):
        p = rng.integers(len(names))
        idx = dict(delta=rng.integers(ds.delta.size), eps_star=rng.integers(ds.eps_star.size), beta=rng.integers(2), gamma=0)
        pt = ds.isel(**idx)
        u, v, r, n = (
            float(x)
            for x in grid_points(kcs, np.deg2rad(float(pt.eps_star)), np.deg2rad(float(pt.beta)), 0.0, reference_speed(kcs))
        )

        def F(th):
            out = rj.evaluate(kcs, rebuild(th), u, v, r, n, np.deg2rad(float(pt.delta)))
            return np.array([float(out.F_Y), float(out.F_Q)])

        h = 1e-6
        e = np.zeros(theta.size)
        e[p] = h
        fd = (F(theta + e) - F(theta - e)) / (2 * h)
        assert float(pt.dF_Y_dtheta.isel(param=p)) == pytest.approx(fd[0], rel=1e-5, abs=1e-9)
        assert float(pt.dF_Q_dtheta.isel(param=p)) == pytest.approx(fd[1], rel=1e-5, abs=1e-11)
    ranks = ds.rank_F_Y_coefficient.values
    assert sorted(ranks) == list(range(1, ranks.size + 1))
    # the longitudinal set cannot influence F_Y or F_Q
    lon = [i for i, nm in enumerate(ds.coefficient.values) if str(nm).startswith("longitudinal.")]
    assert np.all(ds.S_F_Y_coefficient.values[lon] == 0)


SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"


def test_sweep_files_run_end_to_end(tmp_path):
    small = tmp_path / "small.toml"
    small.write_text(
        'kind = "forcemap"\nship = "kcs"\nukc = [1.0, 0.2]\n[axes]\ndelta = {start = -30, stop = 30, step = 10}\n'
        "eps_star = {start = -180, stop = 180, step = 30}\nbeta = [-90.0, 0.0, 90.0]\n[run]\nchunk_points = 50\n"
    )
    assert main(["sweep", str(small), "--out", str(tmp_path / "fm")]) == 0
    ds = xr.open_dataset(tmp_path / "fm" / "forcemap.nc")
    assert ds.F_Y.shape == (2, 7, 13, 3, 1)
    ds.close()
    assert (tmp_path / "fm" / "forcemap_ukc100.png").stat().st_size > 10_000
    for name in ("kcs_fig7_zeta.toml", "kcs_km_bollard.toml"):
        out = tmp_path / name
        assert main(["sweep", str(SWEEPS / name), "--out", str(out)]) == 0
        assert list(out.glob("*.png")) and list(out.glob("*.nc"))
    jac = tmp_path / "jac.toml"
    jac.write_text(
        'kind = "jacobian"\nship = "kcs"\n[axes]\ndelta = [-20.0, 0.0, 20.0]\neps_star = {start = -180, stop = 180, step = 45}\n'
    )
    assert main(["sweep", str(jac), "--out", str(tmp_path / "jac")]) == 0
    assert (tmp_path / "jac" / "ranking.csv").read_text().startswith("coefficient,S_F_Y")


@pytest.mark.parametrize(
    "text, needle",
    [
        ('ship = "kcs"\n', "kind"),
        ('kind = "nope"\nship = "kcs"\n', "kind"),
        ('kind = "forcemap"\nship = "kcs"\n', "[axes]"),
        ('kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = [0.0]\n', "axes.eps_star"),
        ('kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = "x"\neps_star = [0.0]\n', "axes.delta"),
        ('kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = {start = 0, stop = 1}\neps_star = [0.0]\n', "step"),
        ('kind = "forcemap"\nship = "kcs"\ncolour = 1\n', "colour"),
        ('kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = [0.0]\neps_star = [0.0]\ngamma = 95.0\n', "axes.gamma"),
        ('kind = "forcemap"\nship = "kcs"\ntorque_model = "9"\n', "torque_model"),
        ('kind = "fig7"\nship = "kcs"\n[fig7]\nzeta = [1.0]\n', "fig7.eps_star"),
        ('kind = "forcemap"\nship = "nosuchship"\n[axes]\ndelta = [0.0]\neps_star = [0.0]\n', "nosuchship"),
        ('kind = "fig7"\nship = "kcs"\n[fig7]\neps_star = [120.0]\n', "first-quadrant"),
        ('kind = "fig7"\nship = "kcs"\nukc = [1.0, 0.5]\n[fig7]\neps_star = [10.0]\n', "one ukc"),
        ('kind = "fig7"\nship = "kcs"\n[run]\nresume = true\n[fig7]\neps_star = [10.0]\n', "do not apply"),
        ('kind = "forcemap"\nship = "kcs"\ncoefficients = 3\n[axes]\ndelta = [0.0]\neps_star = [0.0]\n', "coefficients"),
        ('kind = "forcemap"\nship = "kcs"\nukc = -0.3\n[axes]\ndelta = [0.0]\neps_star = [0.0]\n', "ukc"),
        ('kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = [0.0, 5.0, 0.0]\neps_star = [0.0]\n', "axes.delta"),
        ('kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = [1e308, -1e308]\neps_star = [0.0]\n', "axes.delta"),
        ('kind = "forcemap"\nship = "kcs"\nV_ref = inf\n[axes]\ndelta = [0.0]\neps_star = [0.0]\n', "V_ref"),
        ('kind = "forcemap"\nship = "kcs"\n[axes]\ndelta = [0.0]\neps_star = [0.0]\n[run]\nformat = "hdf"\n', "run.format"),
        ('kind = "km_bollard"\nship = "kcs"\n[km_bollard]\ndelta = [0.0]\nn = [0.0]\n', "km_bollard.n"),
    ],
)
def test_malformed_sweep_file_names_file_and_key(tmp_path, text, needle):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        from rudderjax.app.sweepfile import run_sweep_file

        run_sweep_file(p, tmp_path / "o")
    assert str(p) in str(e.value) and needle in str(e.value)


def test_python_sweep_file_runs(tmp_path):
    p = tmp_path / "s.py"
    p.write_text(
        "import argparse, numpy as np, rudderjax as rj\nfrom rudderjax.app.forcemap_job import force_map_2d, write_force_map\n"
        "def main(argv):\n    a = argparse.ArgumentParser(); a.add_argument('--out'); o = a.parse_args(argv).out\n"
        "    write_force_map(force_map_2d(rj.load_ship('kcs'), delta=[0.0, 10.0], eps_star=[0.0, 45.0]), o)\n"
    )
    assert main(["sweep", str(p), "--out", str(tmp_path / "py")]) == 0
    assert (tmp_path / "py" / "forcemap.nc").exists()


def test_jit_grad_of_a_sum_of_squares_over_a_map(kcs):
    """The map is differentiable end to end (what calibration over a map needs)."""
    c = kcs.coefficients[1.0]
    e = jnp.deg2rad(jnp.linspace(-170, 170, 35))
    u, v, r, n = grid_points(kcs, e, 0.0, 0.0, reference_speed(kcs))
    g = jax.jit(jax.grad(lambda c: jnp.sum(rj.evaluate(kcs, c, u, v, r, n, 0.2).F_Y ** 2)))(c)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(g))
