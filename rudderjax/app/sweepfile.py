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

    [run]                        # optional (forcemap): chunk size and resume
    chunk_points = 131072
    resume = false

    [fig7]                       # kind = "fig7"
    eps_star = [10.0, 30.0]
    zeta = { start = 0.2, stop = 2.0, step = 0.02 }

    [km_bollard]                 # kind = "km_bollard"
    delta = { start = -35, stop = 35, step = 1 }
    n = [3.0, 6.0, 9.0]

A sweep may also be a Python file with ``main(argv)`` accepting ``--out DIR``; it is run as is.
Every missing or malformed key is an error naming the file and the key.
"""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import numpy as np

from ..io import InputError

__all__ = ["run_sweep_file"]

KINDS = ("forcemap", "fig7", "km_bollard", "jacobian")
_TOP = {"kind", "ship", "coefficients", "torque_model", "ukc", "V_ref", "axes", "run", "fig7", "km_bollard"}
_SECTIONS = {"forcemap": {"axes", "run"}, "jacobian": {"axes"}, "fig7": {"fig7"}, "km_bollard": {"km_bollard"}}


def _axis(value, path, key):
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
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"{path}: key '{key}.{k}' must be a number, got {v!r}")
        if step <= 0 or stop < start:
            raise InputError(f"{path}: key {key!r} needs step > 0 and stop >= start")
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


def run_sweep_file(path, out_dir) -> list[Path]:
    """Run a sweep file into ``out_dir``; returns the files written."""
    path = Path(path)
    out = Path(out_dir)
    if not path.is_file():
        raise InputError(f"{path}: sweep file not found")
    if path.suffix == ".py":
        return _run_python(path, out)
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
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
    V_ref = doc.get("V_ref")
    if V_ref is not None and (isinstance(V_ref, bool) or not isinstance(V_ref, (int, float)) or V_ref <= 0):
        raise InputError(f"{path}: key 'V_ref' must be a positive number [m/s]")

    misplaced = {k for s in _SECTIONS.values() for k in s} - _SECTIONS[kind]
    misplaced &= set(doc)
    if misplaced:
        raise InputError(f"{path}: table(s) {sorted(misplaced)} do not apply to kind = {kind!r}")
    if kind != "forcemap" and ukc.size > 1:
        raise InputError(f"{path}: key 'ukc': kind = {kind!r} runs at one ukc, got {ukc.tolist()}")
    if "coefficients" in doc and not isinstance(doc["coefficients"], str):
        raise InputError(f"{path}: key 'coefficients' must be a path (string)")

    from ..coefficients import load_coefficients
    from ..ship import load_ship

    try:
        ship = load_ship(_resolve(path, doc["ship"]))
        coefficients = load_coefficients(_resolve(path, doc["coefficients"])) if "coefficients" in doc else None
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    out.mkdir(parents=True, exist_ok=True)
    common = dict(ship=ship, coefficients=coefficients, torque_model=torque_model, V_ref=V_ref)
    try:
        return _run_kind(doc, path, out, kind, ukc, common)
    except InputError:
        raise
    except (ValueError, KeyError, TypeError) as e:
        raise InputError(f"{path}: {type(e).__name__}: {e}") from None


def _run_kind(doc, path, out, kind, ukc, common):
    if kind in ("forcemap", "jacobian"):
        axes = _section(doc, path, "axes", ("delta", "eps_star", "beta", "gamma"), required=("delta", "eps_star"))
        grid = {k: _axis(axes.get(k, 0.0), path, f"axes.{k}") for k in ("delta", "eps_star", "beta", "gamma")}
        if np.any(np.abs(grid["gamma"]) >= 90):
            raise InputError(f"{path}: key 'axes.gamma' must lie in (-90, 90) deg")
        if kind == "forcemap":
            run = _section(doc, path, "run", ("chunk_points", "resume"))
            return _forcemap(out, grid, ukc, run, path, **common)
        return _jacobian(out, grid, ukc, **common)
    if kind == "fig7":
        sec = _section(doc, path, "fig7", ("eps_star", "zeta"), required=("eps_star",))
        eps = _axis(sec["eps_star"], path, "fig7.eps_star")
        zeta = _axis(sec.get("zeta", {"start": 0.2, "stop": 2.0, "step": 0.02}), path, "fig7.zeta")
        return _fig7(out, eps, zeta, float(ukc[0]), **common)
    sec = _section(doc, path, "km_bollard", ("delta", "n"), required=("delta", "n"))
    return _km(
        out,
        _axis(sec["delta"], path, "km_bollard.delta"),
        _axis(sec["n"], path, "km_bollard.n"),
        float(ukc[0]),
        **common,
    )


def _forcemap(out, grid, ukc, run, path, *, ship, coefficients, torque_model, V_ref):
    from ..forcemap import CHUNK_POINTS, force_map
    from .plots import plot_sweep, save_figure

    chunk = run.get("chunk_points", CHUNK_POINTS)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise InputError(f"{path}: key 'run.chunk_points' must be a positive integer")
    resume = run.get("resume", False)
    if not isinstance(resume, bool):
        raise InputError(f"{path}: key 'run.resume' must be true or false")
    nc = out / "forcemap.nc"
    ds = force_map(
        ship,
        coefficients,
        **grid,
        ukc=ukc,
        torque_model=torque_model,
        V_ref=V_ref,
        chunk_points=chunk,
        out=nc,
        resume=resume,
    )
    pngs = [save_figure(fig, out / f"forcemap_ukc{100 * ukc:.0f}.png", dpi=100) for ukc, fig in plot_sweep(ds).items()]
    ds.close()
    return [nc, *pngs]


def _jacobian(out, grid, ukc, *, ship, coefficients, torque_model, V_ref):
    from ..sensitivity import jacobian_map
    from .plots import plot_sensitivity, save_figure

    ds = jacobian_map(ship, coefficients, **grid, ukc=float(ukc[0]), torque_model=torque_model, V_ref=V_ref)
    nc = out / "jacobian.nc"
    ds.to_netcdf(nc)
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


def _fig7(out, eps, zeta, ukc, *, ship, coefficients, torque_model, V_ref):
    from ..studies import fig7
    from .plots import plot_fig7, save_figure

    ds = fig7(ship, coefficients, eps_star_deg=eps, zeta=zeta, ukc=ukc)
    nc = out / "fig7.nc"
    ds.to_netcdf(nc)
    return [nc, save_figure(plot_fig7(ds), out / "fig7.png", dpi=110)]


def _km(out, delta, n, ukc, *, ship, coefficients, torque_model, V_ref):
    from ..studies import km_bollard_study
    from .plots import plot_km_bollard, save_figure

    ds = km_bollard_study(ship, coefficients, delta_deg=delta, n=n, ukc=ukc)
    nc = out / "km_bollard.nc"
    ds.to_netcdf(nc)
    return [nc, save_figure(plot_km_bollard(ds), out / "km_bollard.png", dpi=110)]


def _run_python(path: Path, out: Path) -> list[Path]:
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "main"):
        raise InputError(f"{path}: a Python sweep file must define main(argv)")
    before = set(out.rglob("*")) if out.exists() else set()
    module.main(["--out", str(out)])
    return sorted(p for p in out.rglob("*") if p.is_file() and p not in before)
