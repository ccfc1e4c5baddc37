"""Sweep definition files (TOML) run by ``rudderjax sweep FILE --out DIR``.

A sweep file names one study (``kind``) and its grid; copy one from ``sweeps/`` and edit it::

    kind = "forcemap"            # forcemap | fig7 | km_bollard | jacobian
    ship = "kcs"                 # built-in name or ship TOML (relative to this file)
    coefficients = "fit.json"    # optional coefficient file (default: the ship's)
    torque_model = "5.3"         # optional: "2.9", "5.3", "5.12"
    ukc = [1.0, 0.5]             # optional: a number or a list (default 1.0)

    [axes]                       # forcemap, jacobian: a number, a list, or {start, stop, step} [deg]
    delta = { start = -35, stop = 35, step = 1 }
    eps_star = { start = -180, stop = 180, step = 2 }
    beta = 0.0
    gamma = 0.0

    [run]                        # optional (forcemap): chunk size, resume, file format
    chunk_points = 131072
    resume = false               # true: continue an interrupted run of the same sweep into the same --out
    format = "netcdf"            # or "zarr" (forcemap.zarr; needs rudderjax[zarr])

    [fig7]                       # kind = "fig7"
    eps_star = [10.0, 30.0]
    zeta = { start = 0.2, stop = 2.0, step = 0.02 }

    [km_bollard]                 # kind = "km_bollard"
    delta = { start = -35, stop = 35, step = 1 }
    n = [3.0, 6.0, 9.0]

A sweep may also be a Python file with ``main(argv)`` accepting ``--out DIR``; it is run as is.
Every missing or malformed key is an error naming the file and the key: angles outside [-180, 180] deg
(gamma in (-90, 90)), a value repeated in an axis, a ukc that is not > 0, a grid larger than the
command's ``--max-points``. The files are written into a staging folder and moved into ``--out`` when
all are written (:mod:`rudderjax.app.outputs`); an interrupted forcemap sweep keeps its staging folder,
and ``[run] resume = true`` continues from it.
"""

from __future__ import annotations

import importlib.util
import shutil
import tomllib
from pathlib import Path

import numpy as np

from ..io import InputError, read_text
from .outputs import Interrupted, output_folder

__all__ = ["run_sweep_file"]

KINDS = ("forcemap", "fig7", "km_bollard", "jacobian")
_TOP = {"kind", "ship", "coefficients", "torque_model", "ukc", "V_ref", "axes", "run", "fig7", "km_bollard"}
_ANGLES = {"axes.delta", "axes.eps_star", "axes.beta", "fig7.eps_star", "km_bollard.delta"}  # in [-180, 180] deg
_SECTIONS = {"forcemap": {"axes", "run"}, "jacobian": {"axes"}, "fig7": {"fig7"}, "km_bollard": {"km_bollard"}}


def _axis(value, path, key, limit=None):
    """An axis of the sweep from a number, a list or {start, stop, step}; at most ``limit`` values (counted
    before the array is built), each once; angles in [-180, 180] deg."""
    a = _axis_values(value, path, key, limit)
    values, counts = np.unique(a, return_counts=True)
    if np.any(counts > 1):
        raise InputError(f"{path}: key {key!r} repeats the value(s) {values[counts > 1].tolist()}; give each value once")
    if key in _ANGLES and np.any(np.abs(a) > 180.0 + 1e-9):
        raise InputError(f"{path}: key {key!r} must lie in [-180, 180] deg, got {a.min():g}..{a.max():g}")
    return a


def _count(value) -> int:
    """The number of values an axis entry will have (1 for anything malformed: :func:`_axis` names it)."""
    if isinstance(value, list):
        return max(1, len(value))
    if isinstance(value, dict):
        try:
            start, stop, step = (float(value[k]) for k in ("start", "stop", "step"))
            return max(1, int((stop - start) / step + 0.5) + 1) if step > 0 and np.isfinite(start + stop + step) else 1
        except (KeyError, TypeError, ValueError):
            return 1
    return 1


def _axis_values(value, path, key, limit):
    if isinstance(value, bool):
        raise InputError(f"{path}: key {key!r} must be a number, a list of numbers or {{start, stop, step}}")
    if isinstance(value, (int, float)):
        if not np.isfinite(value):
            raise InputError(f"{path}: key {key!r} must be finite, got {value!r}")
        return np.array([float(value)])
    if isinstance(value, list):
        if not value or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise InputError(f"{path}: key {key!r} must be a non-empty list of numbers")
        if not all(np.isfinite(value)):
            raise InputError(f"{path}: key {key!r} must hold finite numbers, got {value!r}")
        return np.asarray(value, float)
    if isinstance(value, dict):
        missing = [k for k in ("start", "stop", "step") if k not in value]
        if missing:
            raise InputError(f"{path}: key {key!r} is missing {missing}")
        extra = set(value) - {"start", "stop", "step"}
        if extra:
            raise InputError(f"{path}: unknown key(s) {sorted(f'{key}.{e}' for e in extra)}")
        start, stop, step = (value[k] for k in ("start", "stop", "step"))
        for k, v in (("start", start), ("stop", stop), ("step", step)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise InputError(f"{path}: key '{key}.{k}' must be a finite number, got {v!r}")
        if step <= 0 or stop < start:
            raise InputError(f"{path}: key {key!r} needs step > 0 and stop >= start")
        count = int((stop - start) / step + 0.5) + 1
        if limit is not None and count > limit:
            raise InputError(f"{path}: key {key!r} has {count:,} values, more than --max-points {limit:,} (a larger step?)")
        return np.arange(start, stop + 0.5 * step, step, dtype=float)
    raise InputError(f"{path}: key {key!r} must be a number, a list of numbers or {{start, stop, step}}")


def _section(doc, path, name, allowed, required=()):
    sec = doc.get(name)
    if sec is None:
        if required:
            raise InputError(f"{path}: missing table [{name}] (keys {list(required)})")
        return {}
    if not isinstance(sec, dict):
        raise InputError(f"{path}: key {name!r} must be a table ([{name}])")
    extra = set(sec) - set(allowed)
    if extra:
        raise InputError(f"{path}: unknown key(s) {sorted(f'{name}.{e}' for e in extra)}")
    for k in required:
        if k not in sec:
            raise InputError(f"{path}: missing key '{name}.{k}'")
    return sec


def _resolve(path: Path, value: str) -> str:
    p = Path(value)
    if p.suffix in (".toml", ".json") and not p.is_absolute():
        return str(path.parent / p)
    return value


def run_sweep_file(path, out_dir, *, max_points: int | None = None, history: str | None = None, echo=None) -> list[Path]:
    """Run a sweep file into ``out_dir``; returns the files written (their final paths).

    Args:
        path: the sweep file (TOML, or Python with ``main(argv)``).
        out_dir: the output folder; written whole or not at all (:func:`rudderjax.app.outputs.output_folder`).
        max_points: refuse a grid of more points (checked before anything is built or written).
        history: the CF ``history`` attribute of the files (default: the time and the version).
        echo: a function for one-line notes (e.g. ``print``), or None.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: sweep file not found")
    if path.suffix == ".py":
        with output_folder(out_dir, inputs=[path]) as staging:
            written = _run_python(path, staging)
        return [Path(out_dir) / p for p in written]
    try:
        doc = tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    kind, ukc, common, inputs = _check_top(doc, path)
    plan = _plan_kind(doc, path, kind, ukc, max_points)
    if echo is not None:
        echo(f"rudderjax sweep: {path.name}: kind {kind}, ship {common['ship'].name}, ukc {ukc.tolist()}")
    with output_folder(out_dir, inputs=inputs, resumable=kind == "forcemap") as staging:
        try:
            files = _run_kind(plan, path, staging, Path(out_dir), kind, ukc, common, history)
        except InputError:
            raise
        except (ValueError, KeyError, TypeError) as e:
            raise InputError(f"{path}: {type(e).__name__}: {e}") from None
    return [Path(out_dir) / f.name for f in files]


def _check_top(doc, path):
    """kind, ukc, the ship and coefficients of a sweep file, and its input files; errors name the key."""
    extra = set(doc) - _TOP
    if extra:
        raise InputError(f"{path}: unknown key(s) {sorted(extra)}")
    for key in ("kind", "ship"):
        if key not in doc:
            raise InputError(f"{path}: missing key {key!r}")
        if not isinstance(doc[key], str):
            raise InputError(f"{path}: key {key!r} must be a string")
    kind = doc["kind"]
    if kind not in KINDS:
        raise InputError(f"{path}: key 'kind' must be one of {list(KINDS)}, got {kind!r}")
    torque_model = doc.get("torque_model", "5.3")
    if torque_model not in ("2.9", "5.3", "5.12"):
        raise InputError(f"{path}: key 'torque_model' must be '2.9', '5.3' or '5.12', got {torque_model!r}")
    ukc = _axis(doc.get("ukc", 1.0), path, "ukc")
    if np.any(ukc <= 0):
        raise InputError(f"{path}: key 'ukc' must be > 0 (a fraction of the draft), got {ukc.tolist()}")
    V_ref = doc.get("V_ref")
    if V_ref is not None and (isinstance(V_ref, bool) or not isinstance(V_ref, (int, float)) or not 0 < V_ref < np.inf):
        raise InputError(f"{path}: key 'V_ref' must be a finite number > 0 [m/s]")

    misplaced = {k for s in _SECTIONS.values() for k in s} - _SECTIONS[kind]
    misplaced &= set(doc)
    if misplaced:
        raise InputError(f"{path}: table(s) {sorted(misplaced)} do not apply to kind = {kind!r}")
    if kind != "forcemap" and ukc.size > 1:
        raise InputError(f"{path}: key 'ukc': kind = {kind!r} runs at one ukc, got {ukc.tolist()}")
    if "coefficients" in doc and not isinstance(doc["coefficients"], str):
        raise InputError(f"{path}: key 'coefficients' must be a path (string)")

    from ..coefficient_files import load_coefficients
    from ..ship import load_ship

    ship_file = _resolve(path, doc["ship"])
    coefficients_file = _resolve(path, doc["coefficients"]) if "coefficients" in doc else None
    try:
        ship = load_ship(ship_file)
        coefficients = load_coefficients(coefficients_file) if coefficients_file else None
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    common = dict(ship=ship, coefficients=coefficients, torque_model=torque_model, V_ref=V_ref)
    inputs = [path, ship_file if Path(ship_file).is_file() else None, coefficients_file]
    return kind, ukc, common, inputs


def _plan_kind(doc, path, kind, ukc, max_points):
    """The checked sections of the sweep's kind: its axes (sizes within ``max_points``) and options."""
    if kind in ("forcemap", "jacobian"):
        axes = _section(doc, path, "axes", ("delta", "eps_star", "beta", "gamma"), required=("delta", "eps_star"))
        names = ("delta", "eps_star", "beta", "gamma")
        counts = [ukc.size, *(_count(axes.get(k, 0.0)) for k in names)]  # before any axis is built
        points = int(np.prod(counts, dtype=object))
        if max_points is not None and points > max_points:
            shape = " x ".join(str(n) for n in counts)
            raise InputError(f"{path}: [axes]: the grid has {shape} = {points:,} points, more than --max-points {max_points:,}")
        grid = {k: _axis(axes.get(k, 0.0), path, f"axes.{k}", max_points) for k in names}
        if np.any(np.abs(grid["gamma"]) >= 90):
            raise InputError(f"{path}: key 'axes.gamma' must lie in (-90, 90) deg")
        run = _section(doc, path, "run", ("chunk_points", "resume", "format")) if kind == "forcemap" else {}
        return {"grid": grid, "run": _check_run(run, path)}
    if kind == "fig7":
        sec = _section(doc, path, "fig7", ("eps_star", "zeta"), required=("eps_star",))
        eps = _axis(sec["eps_star"], path, "fig7.eps_star", max_points)
        zeta = _axis(sec.get("zeta", {"start": 0.2, "stop": 2.0, "step": 0.02}), path, "fig7.zeta", max_points)
        if np.any(zeta <= 0):
            raise InputError(f"{path}: key 'fig7.zeta' must hold values > 0 (a wake ratio)")
        return {"eps": eps, "zeta": zeta}
    sec = _section(doc, path, "km_bollard", ("delta", "n"), required=("delta", "n"))
    n = _axis(sec["n"], path, "km_bollard.n", max_points)
    if np.any(n == 0):
        raise InputError(f"{path}: key 'km_bollard.n' must not hold 0 (bollard pull needs a turning propeller)")
    return {"delta": _axis(sec["delta"], path, "km_bollard.delta", max_points), "n": n}


def _check_run(run, path) -> dict:
    from ..forcemap import CHUNK_POINTS

    chunk = run.get("chunk_points", CHUNK_POINTS)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError(f"{path}: key 'run.chunk_points' must be a positive integer")
    resume = run.get("resume", False)
    if not isinstance(resume, bool):
        raise InputError(f"{path}: key 'run.resume' must be true or false")
    fmt = run.get("format", "netcdf")
    if fmt not in ("netcdf", "zarr"):
        raise InputError(f"{path}: key 'run.format' must be 'netcdf' or 'zarr', got {fmt!r}")
    if fmt == "zarr" and importlib.util.find_spec("zarr") is None:
        raise InputError(f"{path}: key 'run.format' = 'zarr' needs the zarr package (pip install 'rudderjax[zarr]')")
    return {"chunk_points": chunk, "resume": resume, "format": fmt}


def _run_kind(plan, path, out, final, kind, ukc, common, history):
    if kind == "forcemap":
        return _forcemap(out, final, plan["grid"], ukc, plan["run"], path, history, **common)
    if kind == "jacobian":
        return _jacobian(out, plan["grid"], ukc, history, **common)
    if kind == "fig7":
        return _fig7(out, plan["eps"], plan["zeta"], float(ukc[0]), history, **common)
    return _km(out, plan["delta"], plan["n"], float(ukc[0]), history, **common)


def _cf(ds, history):
    """A study's Dataset with the CF-1.10 global attributes and angles in ``degree``, ready to write."""
    from ..forcemap.sinks import cf_attributes

    for var in ds.variables.values():
        if var.attrs.get("units") == "deg":
            var.attrs["units"] = "degree"
    ds.attrs.update(cf_attributes(history))
    return ds


def _forcemap(out, final, grid, ukc, run, path, history, *, ship, coefficients, torque_model, V_ref):
    from ..forcemap import force_map
    from .plots import plot_sweep, save_figure

    name = "forcemap.zarr" if run["format"] == "zarr" else "forcemap.nc"
    data = out / name
    if run["resume"] and not data.exists() and (final / name).exists():
        # resume into the finished (or copied-in) file of an earlier run: continue in a copy, replace it at the end
        (shutil.copytree if (final / name).is_dir() else shutil.copy2)(final / name, data)
    elif not run["resume"] and data.exists():
        shutil.rmtree(data) if data.is_dir() else data.unlink()
    try:
        ds = force_map(
            ship,
            coefficients,
            **grid,
            ukc=ukc,
            torque_model=torque_model,
            V_ref=V_ref,
            chunk_points=run["chunk_points"],
            out=data,
            resume=run["resume"],
            history=history,
        )
    except KeyboardInterrupt:
        raise Interrupted(
            f"the chunks computed so far are kept in {data}; set [run] resume = true in {path} and run the same command "
            "to continue"
        ) from None
    except ValueError as e:
        raise InputError(f"{path}: key 'run.resume': {e}" if "cannot resume" in str(e) else f"{path}: {e}") from None
    pngs = [save_figure(fig, out / f"forcemap_ukc{100 * ukc:.0f}.png", dpi=100) for ukc, fig in plot_sweep(ds).items()]
    ds.close()
    return [data, *pngs]


def _jacobian(out, grid, ukc, history, *, ship, coefficients, torque_model, V_ref):
    from ..sensitivity import jacobian_map
    from .plots import plot_sensitivity, save_figure

    ds = jacobian_map(ship, coefficients, **grid, ukc=float(ukc[0]), torque_model=torque_model, V_ref=V_ref)
    nc = out / "jacobian.nc"
    _cf(ds, history).to_netcdf(nc)
    rank = out / "ranking.csv"
    with rank.open("w") as fh:
        fh.write("coefficient,S_F_Y,rank_F_Y,S_F_Q,rank_F_Q\n")
        order = np.argsort(ds.rank_F_Y_coefficient.values)
        for i in order:
            fh.write(
                f"{ds.coefficient.values[i]},{ds.S_F_Y_coefficient.values[i]:.6g},{int(ds.rank_F_Y_coefficient.values[i])},"
                f"{ds.S_F_Q_coefficient.values[i]:.6g},{int(ds.rank_F_Q_coefficient.values[i])}\n"
            )
    files = [nc, rank]
    for comp in ("F_Y", "F_Q"):
        files.append(save_figure(plot_sensitivity(ds, component=comp), out / f"sensitivity_{comp}.png", dpi=100))
    return files


def _fig7(out, eps, zeta, ukc, history, *, ship, coefficients, torque_model, V_ref):
    from ..studies import fig7
    from .plots import plot_fig7, save_figure

    ds = fig7(ship, coefficients, eps_star_deg=eps, zeta=zeta, ukc=ukc)
    nc = out / "fig7.nc"
    _cf(ds, history).to_netcdf(nc)
    return [nc, save_figure(plot_fig7(ds), out / "fig7.png", dpi=110)]


def _km(out, delta, n, ukc, history, *, ship, coefficients, torque_model, V_ref):
    from ..studies import km_bollard_study
    from .plots import plot_km_bollard, save_figure

    ds = km_bollard_study(ship, coefficients, delta_deg=delta, n=n, ukc=ukc)
    nc = out / "km_bollard.nc"
    _cf(ds, history).to_netcdf(nc)
    return [nc, save_figure(plot_km_bollard(ds), out / "km_bollard.png", dpi=110)]


def _run_python(path: Path, out: Path) -> list[Path]:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "main"):
        raise InputError(f"{path}: a Python sweep file must define main(argv)")
    module.main(["--out", str(out)])
    return sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
