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
    # drag_correction = "sin8"        # the n = 0 split of C_T: sin8 (default), window, window:W, none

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

    [steering]            # optional: the steering gear and rudder stock (rudderjax.steering.ship_gear)
    gear = "piston"       # piston, rotary-vane, ram
    Q_max_kNm = 1000.0    # or Q_max [N m]
    max_rate_deg_s = 2.32
    m_rudder = 36640.0    # kg; with r_stock [m] (radius of inertia), or inertia [kg m^2] instead of both
    r_stock = 1.625
    damping = "thin-aerofoil"         # or "paper" (none: (5.7)/(5.10) exactly) or the pitch damping C_q
    stops_deg = 37.0      # the rudder stops; also added_inertia, linear_damping, friction_arm (SI)
"""

from __future__ import annotations

import dataclasses
import tomllib
import warnings
from importlib import resources
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .coefficient_files import load_coefficients
from .coefficients import CoefficientsByUKC, MMGParameters, default_coefficients, kcs_mmg
from .io import InputError, read_text, resolve_path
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
        steering: the ship file's ``[steering]`` section as sorted (key, value) pairs, checked but in
            the file's units (static; ``()`` without one): read by :func:`rudderjax.steering.ship_gear`.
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
    steering: tuple = eqx.field(static=True, default=())


_BUILTIN = {
    "kcs": "kcs.toml",
    "kcs-full": "kcs-full.toml",
    "kvlcc2-hmri": "kvlcc2-hmri.toml",
    "kvlcc2": "kvlcc2.toml",  # full scale, MMG values of Yasukawa & Yoshimura (2015): rudderjax.manoeuvring
    "kvlcc2-model": "kvlcc2-model.toml",
}


def builtin_ships() -> list[str]:
    return sorted(_BUILTIN)


def _ships_dir() -> Path:
    return Path(str(resources.files("rudderjax") / "data" / "ships"))


_SCHEMA = {
    "": {"name": str, "rho": float, "L_pp": float, "B": float, "T": float},
    "propeller": {"D_P": float, "C_T": str},
    "rudder": {"A_R": float, "height": float, "chord": float, "open_water": str},
}
_OPTIONAL = {"propeller": {"C_T_proxy": str, "drag_correction": str}, "reference": {"u": float, "n": float}}
_TABLES = {"propeller", "rudder", "reference", "coefficients", "steering"}

# [steering]: key -> (kind, lower bound, whether the bound is allowed); strings from a fixed choice
_STEERING = {
    "Q_max": (float, 0.0, False), "Q_max_kNm": (float, 0.0, False), "max_rate_deg_s": (float, 0.0, False),
    "m_rudder": (float, 0.0, False), "r_stock": (float, 0.0, False), "inertia": (float, 0.0, False),
    "added_inertia": (float, 0.0, True), "linear_damping": (float, 0.0, True), "friction_arm": (float, 0.0, True),
    "stops_deg": (float, 0.0, False),
}  # fmt: skip
_STEERING_CHOICES = {"gear": ("piston", "rotary-vane", "ram"), "damping": ("thin-aerofoil", "paper")}
_STEERING_EXCLUSIVE = (("Q_max", "Q_max_kNm"), ("inertia", "m_rudder"), ("inertia", "r_stock"))


def _steering_from(doc, path) -> tuple:
    """The checked ``[steering]`` section as sorted (key, value) pairs; ``damping`` may also be a number >= 0."""
    sec = doc.get("steering", {})
    if not isinstance(sec, dict):
        raise InputError(f"{path}: key 'steering' must be a table ([steering])")
    out = {}
    for key, value in sec.items():
        where = f"steering.{key}"
        if key in _STEERING_CHOICES and isinstance(value, str):
            if value not in _STEERING_CHOICES[key]:
                raise InputError(f"{path}: key {where!r} must be one of {', '.join(_STEERING_CHOICES[key])}, got {value!r}")
        elif key in _STEERING or key == "damping":
            _, low, closed = _STEERING.get(key, (float, 0.0, True))
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise InputError(f"{path}: key {where!r} must be a finite number, got {value!r}")
            if value < low or (value == low and not closed):
                raise InputError(f"{path}: key {where!r} must be {'>=' if closed else '>'} {low:g}, got {value!r}")
            value = float(value)
        else:
            known = sorted(set(_STEERING) | set(_STEERING_CHOICES))
            raise InputError(f"{path}: unknown key {where!r} (keys: {', '.join(known)})")
        out[key] = value
    for a, b in _STEERING_EXCLUSIVE:
        if a in out and b in out:
            raise InputError(f"{path}: keys 'steering.{a}' and 'steering.{b}' exclude each other")
    return tuple(sorted(out.items()))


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
    mmg = kcs_mmg()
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
            v = m.get(name, getattr(mmg, name))
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise InputError(f"{path}: key 'coefficients.mmg.{name}' must be a finite number, got {v!r}")
            values[name] = float(v)
        _check_mmg(path, values)
        mmg = MMGParameters(**values)
    return default_coefficients(D_P=D_P, height=height, mmg=mmg)


# Plausible particulars: an error outside (a unit slip: rho in t/m^3, a length in mm), checked per key
_LIMITS = {"rho": (500.0, 2000.0, "kg/m^3, the density of water"), "A_R": (0.0, 1e4, "m^2")}
_MAX_LENGTH = 1000.0  # m; the largest ships are under 500 m long


def _check_particulars(path, vals, prop, rud) -> None:
    """Ranges of the particulars, and the rudder and propeller smaller than the ship (errors name the key)."""
    keys = {**{k: ("", v) for k, v in vals.items() if k != "name"}, **{k: ("propeller", v) for k, v in prop.items()}}
    keys.update({k: ("rudder", v) for k, v in rud.items()})
    for key, (section, value) in keys.items():
        if not isinstance(value, float):
            continue
        where = f"{section}.{key}" if section else key
        low, high, unit = _LIMITS.get(key, (0.0, _MAX_LENGTH, "m"))
        if not low <= value <= high:
            raise InputError(f"{path}: key {where!r} = {value:g} is outside [{low:g}, {high:g}] {unit}")
        if unit == "m" and key != "L_pp" and value >= vals["L_pp"]:
            raise InputError(f"{path}: key {where!r} = {value:g} m is not smaller than L_pp = {vals['L_pp']:g} m")
    ratio = rud["A_R"] / (rud["height"] * rud["chord"])
    if not 0.5 <= ratio <= 2.0:
        warnings.warn(
            f"{path}: rudder.A_R = {rud['A_R']:g} m^2 is {ratio:.3g} x height x chord; check the units (m^2) and that "
            "A_R is the area of this rudder",
            stacklevel=3,
        )
    if prop["D_P"] > rud["height"]:
        warnings.warn(
            f"{path}: propeller.D_P = {prop['D_P']:g} m is larger than rudder.height = {rud['height']:g} m: the default "
            f"eta = D_P/height = {prop['D_P'] / rud['height']:.3g} exceeds 1 (the rudder's share of the jet, eq. (4.21))",
            stacklevel=3,
        )


def _reference(doc, path, *, L_pp: float, D_P: float) -> tuple[float, float]:
    """(u_ref, n_ref) of the [reference] table, or, without one, a derived approach condition (with a warning)."""
    u_ref = _get(doc, path, "reference", "u", float, required=False)
    n_ref = _get(doc, path, "reference", "n", float, required=False)
    if (u_ref is None) != (n_ref is None):
        raise InputError(f"{path}: [reference] needs both 'u' and 'n'")
    if u_ref is None:
        # The approach condition of the paper's KCS (9 knots at 43 rpm): Froude number 0.1, u/(n D_P) = 0.8.
        u_ref = REFERENCE_FROUDE * float(np.sqrt(9.81 * L_pp))
        n_ref = u_ref / (REFERENCE_ADVANCE * D_P)
        warnings.warn(
            f"{path}: no [reference] table; using u = {u_ref:.4g} m/s (Froude number {REFERENCE_FROUDE:g}) and "
            f"n = {n_ref:.4g} 1/s (u/(n D_P) = {REFERENCE_ADVANCE:g}), the KCS approach condition scaled to this ship; "
            "add [reference] u, n to choose",
            stacklevel=3,
        )
        return u_ref, n_ref
    if u_ref == 0 and n_ref == 0:
        raise InputError(f"{path}: key 'reference': u = n = 0 gives V_ref = 0 (every force map would be zero)")
    if abs(n_ref) > 60:
        warnings.warn(f"{path}: key 'reference.n' = {n_ref:g} 1/s; n is in revolutions per second (rpm / 60)", stacklevel=3)
    return u_ref, n_ref


REFERENCE_FROUDE = 0.1  # the derived reference point of a ship file without [reference]
REFERENCE_ADVANCE = 0.8


def _check_mmg(path, v: dict) -> None:
    """MMG values that would give coefficients out of range: an error naming the key."""
    checks = (
        ("epsilon", v["epsilon"] > 0, "must be > 0 (the wake ratio zeta)"),
        ("kappa", v["kappa"] > 0, "must be > 0 (a negative kappa reverses F_Y ahead)"),
        ("kappa", v["kappa"] * v["epsilon"] <= 1, f"x epsilon = K_m = {v['kappa'] * v['epsilon']:.3g} must be <= 1"),
        ("one_minus_wP", v["one_minus_wP"] > 0, "must be > 0 (w_T = 1 - one_minus_wP < 1)"),
        ("gamma_R_pos", v["gamma_R_pos"] >= 0, "must be >= 0 (flow straightening)"),
        ("gamma_R_neg", v["gamma_R_neg"] >= 0, "must be >= 0 (flow straightening)"),
        ("l_R_prime", v["l_R_prime"] <= 0, "must be <= 0 (k_Hr = -2 l_R' k_Hv >= 0)"),
    )
    for name, ok, why in checks:
        if not ok:
            raise InputError(f"{path}: key 'coefficients.mmg.{name}' = {v[name]:g} {why}")


_MAX_GAP_DEG = 45.0  # a table gap wider than this is interpolated linearly across it: a warning


def _check_gaps(path, curve, ow) -> None:
    for key, table in (("propeller.C_T", curve.jet), ("rudder.open_water", ow.C_L)):
        k = table.knots_deg()
        if k.size < 2:
            continue
        gaps = np.diff(np.append(k, k[0] + 360.0))
        i = int(np.argmax(gaps))
        if gaps[i] > _MAX_GAP_DEG:
            warnings.warn(
                f"{path}: key {key!r}: the table has no point between {k[i]:g} and {(k[i] + gaps[i] + 180) % 360 - 180:g} deg "
                f"(a {gaps[i]:g} deg gap, interpolated linearly)",
                stacklevel=3,
            )


def load_ship(name_or_path) -> Ship:
    """Load a built-in ship (``"kcs"``: model scale 1/52.667, ``"kcs-full"``: full scale) or a TOML file.

    Every missing or malformed key raises :class:`rudderjax.io.InputError` naming the file and key.
    """
    key = str(name_or_path)
    path = _ships_dir() / _BUILTIN[key] if key in _BUILTIN else Path(key)
    if not path.is_file():
        raise InputError(f"{path}: no such ship file (built-in ships: {', '.join(builtin_ships())})")
    try:
        doc = tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    _check_unknown(doc, path)
    vals = {k: _get(doc, path, "", k, t) for k, t in _SCHEMA[""].items()}
    prop = {k: _get(doc, path, "propeller", k, t) for k, t in _SCHEMA["propeller"].items()}
    rud = {k: _get(doc, path, "rudder", k, t) for k, t in _SCHEMA["rudder"].items()}
    _check_particulars(path, vals, prop, rud)
    proxy = _get(doc, path, "propeller", "C_T_proxy", str, required=False)
    drag = _get(doc, path, "propeller", "drag_correction", str, required=False) or "sin8"
    try:
        curve = load_thrust_curve(prop["C_T"], base_dir=path.parent, proxy=proxy, drag=drag)
    except (InputError, ValueError) as e:
        key = "propeller.drag_correction" if "drag correction" in str(e) else "propeller.C_T"
        raise InputError(f"{path}: key {key!r}: {e}") from None
    try:
        ow = load_open_water(resolve_path(rud["open_water"], path.parent))
    except InputError as e:
        raise InputError(f"{path}: key 'rudder.open_water': {e}") from None
    _check_gaps(path, curve, ow)
    u_ref, n_ref = _reference(doc, path, L_pp=vals["L_pp"], D_P=prop["D_P"])
    coefficients = _coefficients_from(doc, path, D_P=prop["D_P"], height=rud["height"])
    steering = _steering_from(doc, path)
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
        steering=steering,
    )


def mirror_ship(ship: Ship) -> Ship:
    """The starboard twin of a (portside) ship: mirrored open water and coefficients (Appendix 2)."""
    from .coefficients import mirror_coefficients

    return eqx.tree_at(
        lambda s: (s.rudder.open_water, s.coefficients),
        ship,
        (ship.rudder.open_water.mirrored(), mirror_coefficients(ship.coefficients)),
    )
