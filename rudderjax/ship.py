"""Ships: particulars, propeller, rudder and default coefficients; built-in ``kcs``, ``kcs-full``, or a TOML file.

Ship file (TOML). Lengths in m, areas in m^2, density in kg/m^3; relative paths are resolved
against the TOML file's folder, and ``builtin:NAME`` names a file of the package data
(``rudderjax/data/NAME``), so a copied built-in ship file keeps working::

    name = "my-ship"
    rho = 1000.0          # water density
    L_pp = 4.367          # length between perpendiculars
    B = 0.611             # breadth
    T = 0.2051            # draft

    [propeller]
    D_P = 0.150
    C_T = "wageningen:B5-75:1.0"      # or a CSV: eps_deg,C_T (4 quadrants) or J,KT (+ C_T_proxy)
    # C_T_proxy = "wageningen:B5-75:1.0"

    [rudder]
    A_R = 0.0196          # total rudder area
    height = 0.188        # rudder height b
    chord = 0.1044        # mean chord
    open_water = "rudder.csv"         # alpha_deg,C_L,C_D,c_P (c_P aft of the stock, chords)

    [reference]           # optional: the operating point that scales force maps
    u = 0.638             # m/s
    n = 5.20              # 1/s

    [coefficients]        # optional
    file = "coefficients.json"        # a coefficient file; otherwise defaults from [mmg]
    # [coefficients.mmg] epsilon, kappa, one_minus_wP, gamma_R_pos, gamma_R_neg, l_R_prime
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .coefficients import KCS_MMG, CoefficientsByUKC, MMGParameters, default_coefficients, load_coefficients
from .io import InputError, resolve_path
from .openwater import OpenWater, load_open_water
from .propeller import ThrustCurve, load_thrust_curve

__all__ = ["Propeller", "Rudder", "Ship", "load_ship", "builtin_ships", "mirror_ship"]


class Propeller(eqx.Module):
    """Propeller diameter D_P [m] and thrust curve C_T(eps)."""

    D_P: jnp.ndarray
    C_T: ThrustCurve


class Rudder(eqx.Module):
    """Rudder area A_R [m^2], height b [m], mean chord [m] and open-water characteristics."""

    A_R: jnp.ndarray
    height: jnp.ndarray
    chord: jnp.ndarray
    open_water: OpenWater


class Ship(eqx.Module):
    """A ship with one rudder behind one propeller (see :func:`rudderjax.twin_rudder_forces` for twins).

    Attributes:
        name: ship name (static).
        rho: water density [kg/m^3]; L_pp, B, T: particulars [m].
        propeller, rudder: see :class:`Propeller`, :class:`Rudder`.
        u_ref, n_ref: reference operating point [m/s], [1/s] that scales force maps.
        coefficients: the default coefficient sets, one per under-keel clearance.
        source: the file the ship was read from (static).
    """

    name: str = eqx.field(static=True)
    rho: jnp.ndarray
    L_pp: jnp.ndarray
    B: jnp.ndarray
    T: jnp.ndarray
    propeller: Propeller
    rudder: Rudder
    u_ref: jnp.ndarray
    n_ref: jnp.ndarray
    coefficients: CoefficientsByUKC
    source: str = eqx.field(static=True, default="")


_BUILTIN = {"kcs": "kcs.toml", "kcs-full": "kcs-full.toml"}


def builtin_ships() -> list[str]:
    return sorted(_BUILTIN)


def _ships_dir() -> Path:
    return Path(str(resources.files("rudderjax") / "data" / "ships"))


_SCHEMA = {
    "": {"name": str, "rho": float, "L_pp": float, "B": float, "T": float},
    "propeller": {"D_P": float, "C_T": str},
    "rudder": {"A_R": float, "height": float, "chord": float, "open_water": str},
}
_OPTIONAL = {"propeller": {"C_T_proxy": str}, "reference": {"u": float, "n": float}}
_TABLES = {"propeller", "rudder", "reference", "coefficients"}


def _get(doc, path, section, key, kind, *, required=True):
    where = f"{section}.{key}" if section else key
    table = doc if not section else doc.get(section, {})
    if key not in table:
        if required:
            raise InputError(f"{path}: missing key {where!r}")
        return None
    value = table[key]
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{path}: key {where!r} must be a number, got {value!r}")
        value = float(value)
        if not np.isfinite(value):
            raise InputError(f"{path}: key {where!r} must be finite, got {value!r}")
        if key != "u" and key != "n" and value <= 0:
            raise InputError(f"{path}: key {where!r} must be positive, got {value!r}")
    elif kind is str and not isinstance(value, str):
        raise InputError(f"{path}: key {where!r} must be a string, got {value!r}")
    return value


def _check_unknown(doc, path):
    allowed_top = set(_SCHEMA[""]) | _TABLES
    for key in doc:
        if key not in allowed_top:
            raise InputError(f"{path}: unknown key {key!r}")
    for section in ("propeller", "rudder", "reference"):
        if section in doc:
            if not isinstance(doc[section], dict):
                raise InputError(f"{path}: key {section!r} must be a table ([{section}])")
            allowed = set(_SCHEMA.get(section, {})) | set(_OPTIONAL.get(section, {}))
            for key in doc[section]:
                if key not in allowed:
                    raise InputError(f"{path}: unknown key '{section}.{key}'")


def _coefficients_from(doc, path, *, D_P, height) -> CoefficientsByUKC:
    sec = doc.get("coefficients", {})
    if not isinstance(sec, dict):
        raise InputError(f"{path}: key 'coefficients' must be a table ([coefficients])")
    unknown = set(sec) - {"file", "mmg"}
    if unknown:
        raise InputError(f"{path}: unknown key(s) {sorted('coefficients.' + k for k in unknown)}")
    if "file" in sec:
        file = _get(doc, path, "coefficients", "file", str)
        fpath = resolve_path(file, path.parent)
        try:
            return load_coefficients(fpath)
        except InputError as e:
            raise InputError(f"{path}: key 'coefficients.file': {e}") from None
    mmg = KCS_MMG
    if "mmg" in sec:
        m = sec["mmg"]
        names = [f.name for f in dataclasses.fields(MMGParameters)]
        if not isinstance(m, dict):
            raise InputError(f"{path}: key 'coefficients.mmg' must be a table")
        bad = set(m) - set(names)
        if bad:
            raise InputError(f"{path}: unknown key(s) {sorted('coefficients.mmg.' + k for k in bad)}")
        values = {}
        for name in names:
            v = m.get(name, getattr(KCS_MMG, name))
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"{path}: key 'coefficients.mmg.{name}' must be a number, got {v!r}")
            values[name] = float(v)
        mmg = MMGParameters(**values)
    return default_coefficients(D_P=D_P, height=height, mmg=mmg)


def load_ship(name_or_path) -> Ship:
    """Load a built-in ship (``"kcs"``: model scale 1/52.667, ``"kcs-full"``: full scale) or a TOML file.

    Every missing or malformed key raises :class:`rudderjax.io.InputError` naming the file and key.
    """
    key = str(name_or_path)
    path = _ships_dir() / _BUILTIN[key] if key in _BUILTIN else Path(key)
    if not path.is_file():
        raise InputError(f"{path}: no such ship file (built-in ships: {', '.join(builtin_ships())})")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    _check_unknown(doc, path)
    vals = {k: _get(doc, path, "", k, t) for k, t in _SCHEMA[""].items()}
    prop = {k: _get(doc, path, "propeller", k, t) for k, t in _SCHEMA["propeller"].items()}
    rud = {k: _get(doc, path, "rudder", k, t) for k, t in _SCHEMA["rudder"].items()}
    proxy = _get(doc, path, "propeller", "C_T_proxy", str, required=False)
    try:
        curve = load_thrust_curve(prop["C_T"], base_dir=path.parent, proxy=proxy)
    except (InputError, ValueError) as e:
        raise InputError(f"{path}: key 'propeller.C_T': {e}") from None
    try:
        ow = load_open_water(resolve_path(rud["open_water"], path.parent))
    except InputError as e:
        raise InputError(f"{path}: key 'rudder.open_water': {e}") from None
    u_ref = _get(doc, path, "reference", "u", float, required=False)
    n_ref = _get(doc, path, "reference", "n", float, required=False)
    if (u_ref is None) != (n_ref is None):
        raise InputError(f"{path}: [reference] needs both 'u' and 'n'")
    if u_ref is None:
        # Without a reference point, use the bollard pull at a propeller tip speed 0.7 pi n D = 5 m/s.
        u_ref, n_ref = 0.0, 5.0 / (0.7 * np.pi * prop["D_P"])
    coefficients = _coefficients_from(doc, path, D_P=prop["D_P"], height=rud["height"])
    f = lambda x: np.asarray(float(x))  # noqa: E731
    return Ship(
        name=vals["name"],
        rho=f(vals["rho"]),
        L_pp=f(vals["L_pp"]),
        B=f(vals["B"]),
        T=f(vals["T"]),
        propeller=Propeller(D_P=f(prop["D_P"]), C_T=curve),
        rudder=Rudder(A_R=f(rud["A_R"]), height=f(rud["height"]), chord=f(rud["chord"]), open_water=ow),
        u_ref=f(u_ref),
        n_ref=f(n_ref),
        coefficients=coefficients,
        source=str(path),
    )


def mirror_ship(ship: Ship) -> Ship:
    """The starboard twin of a (portside) ship: mirrored open water and coefficients (Appendix 2)."""
    from .coefficients import mirror_coefficients

    return eqx.tree_at(
        lambda s: (s.rudder.open_water, s.coefficients),
        ship,
        (ship.rudder.open_water.mirrored(), mirror_coefficients(ship.coefficients)),
    )
