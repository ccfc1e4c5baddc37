"""Manoeuvring ships: a :class:`rudderjax.Ship` (propeller, rudder, four-quadrant coefficients) with the
MMG data that :class:`rudderjax.Ship` does not hold: masses, added masses, hull derivatives, the propeller's
and the rudder's interaction values, the MMG reference rudder and thrust polynomial, the approach speed
and the rudder rate.

The ship loader story: :func:`rudderjax.load_ship` (``NAME`` or a ship TOML) gives the :class:`~rudderjax.Ship`
of the rudder model; :func:`load_manoeuvring_ship` (``NAME``, or ``PATH[#NAME]`` of an MMG data file) gives
a :class:`ManoeuvringShip` that holds that same :class:`~rudderjax.Ship` (``mship.ship``, loaded by the
data file's ``ship`` key) with the MMG data around it. A built-in name means the same ship to both.

Built-in: ``kvlcc2`` (full scale, L_pp 320 m), ``kvlcc2-model`` (1/45.7, L_pp 7 m), ``kcs-full`` and
``kcs`` (the package's KCS ships with the KCS MMG values of the package data). The MMG data files are
``rudderjax/data/ships/kvlcc2-mmg.toml`` and ``kcs-mmg.toml`` (format: docs/guides/manoeuvring.md;
sources in their headers and in docs/data.md). A user file of the same format is accepted as a path,
``PATH`` (one ship in it) or ``PATH#NAME``.
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

from .._numerics import as_real
from ..io import InputError, read_mmg_csv, read_numeric_csv, resolve_path
from ..model import select_coefficients
from ..ship import Ship, builtin_ships, load_ship
from .hull import Hull, HullBetaR, make_hull
from .propeller import MMGThrust, PropellerInteraction
from .rudder import MMGRudder, RudderInteraction

__all__ = ["MassProperties", "ManoeuvringShip", "load_manoeuvring_ship", "builtin_manoeuvring_ships", "mmg_open_water"]

_BUILTIN = {
    "kvlcc2": ("kvlcc2-mmg.toml", "kvlcc2"),
    "kvlcc2-model": ("kvlcc2-mmg.toml", "kvlcc2-model"),
    "kcs-full": ("kcs-mmg.toml", "kcs-full"),
    "kcs": ("kcs-mmg.toml", "kcs"),
}


class MassProperties(eqx.Module):
    """Mass m [kg], centre of gravity x_G [m] forward of midship, yaw inertia I_zG [kg m^2] about G, and
    the added masses m_x, m_y [kg] and added yaw inertia J_z [kg m^2] of the MMG equations (eq. (4))."""

    m: jax.Array
    x_G: jax.Array
    I_zG: jax.Array
    m_x: jax.Array
    m_y: jax.Array
    J_z: jax.Array


class ManoeuvringShip(eqx.Module):
    """A ship for the 3-DOF manoeuvring model. Every numeric field is a traced leaf (``jax.grad`` reaches it).

    Attributes:
        name: the ship's name (static).
        ship: the :class:`rudderjax.Ship` (particulars rho, L_pp, B, T = d; propeller; rudder).
        coefficients: the four-quadrant coefficient set (ukc 1.0 of the ship's).
        mass: :class:`MassProperties`; hull: :class:`~rudderjax.manoeuvring.hull.Hull` or
            :class:`~rudderjax.manoeuvring.hull.HullBetaR`.
        propeller: the propeller-hull values (:class:`~rudderjax.manoeuvring.PropellerInteraction`).
        interaction: the rudder-hull values both rudders use (:class:`~rudderjax.manoeuvring.RudderInteraction`).
        mmg_rudder: the MMG standard rudder of the data file (:class:`~rudderjax.manoeuvring.MMGRudder`),
            the reference rudder (``rudder=mship.mmg_rudder``).
        mmg_thrust: the MMG open-water polynomial of the data file (:class:`~rudderjax.manoeuvring.MMGThrust`).
        U0: approach speed [m/s]; max_rate: rudder rate of the steering [rad/s].
        source: the MMG data file (static).
    """

    name: str = eqx.field(static=True)
    ship: Ship
    coefficients: object
    mass: MassProperties
    hull: object
    propeller: PropellerInteraction
    interaction: RudderInteraction
    mmg_rudder: MMGRudder
    mmg_thrust: MMGThrust
    U0: jax.Array
    max_rate: jax.Array
    source: str = eqx.field(static=True, default="")

    @property
    def L_pp(self):
        return self.ship.L_pp

    @property
    def time_scale(self) -> float:
        """L_pp / U0 [s] (concrete): the scale of default time steps and durations."""
        return float(self.ship.L_pp) / float(self.U0)


def builtin_manoeuvring_ships() -> list[str]:
    return sorted(_BUILTIN)


def _ships_dir() -> Path:
    return Path(str(resources.files("rudderjax") / "data" / "ships"))


_HULL_KEYS = {"v-r": [f.name for f in dataclasses.fields(Hull)], "beta-r": [f.name for f in dataclasses.fields(HullBetaR)]}
# the data file's [propeller] and [rudder] keys, by the component that holds them
_PROPELLER_INTERACTION = [f.name for f in dataclasses.fields(PropellerInteraction)]
_MMG_THRUST = [f.name for f in dataclasses.fields(MMGThrust)]
_RUDDER_INTERACTION = [f.name for f in dataclasses.fields(RudderInteraction)]
_MMG_RUDDER = [f.name for f in dataclasses.fields(MMGRudder) if f.name != "A_R"]  # A_R: A_R_over_Ld, or the ship's
_PROPELLER_KEYS = _PROPELLER_INTERACTION + _MMG_THRUST
_RUDDER_KEYS = _RUDDER_INTERACTION + _MMG_RUDDER
_SHIP_KEYS = {"ship": str, "volume": float, "x_G": float, "approach_speed": float, "rudder_rate_deg_s": float}
_MASS_KEYS = ["k_zz", "m_x", "m_y", "J_z"]

# the symbols of rudderjax/data/kcs-kp505-mmg/kcs_mmg_parameters_as_transcribed.csv, by the names here
_CSV_SYMBOLS = {
    "hull": {
        "X0": "X0", "Xbb": "X_bb", "Xbr_minus_my": "X_br", "Xrr": "X_rr", "Xbbbb": "X_bbbb", "Yb": "Y_b",
        "Yr_minus_mx": "Y_r", "Ybbb": "Y_bbb", "Ybbr": "Y_bbr", "Ybrr": "Y_brr", "Yrrr": "Y_rrr", "Nb": "N_b", "Nr": "N_r",
        "Nbbb": "N_bbb", "Nbbr": "N_bbr", "Nbrr": "N_brr", "Nrrr": "N_rrr",
    },
    "propeller": {"one_minus_tP": "t_P", "one_minus_wP": "w_P0", "xP_prime": "x_P"},
    "rudder": {
        "one_minus_tR": "t_R", "aH": "a_H", "xH_prime": "x_H", "xR_prime": "x_R", "f_alpha": "f_alpha", "epsilon": "epsilon",
        "kappa": "kappa", "gamma_R_pos": "gamma_R_pos", "gamma_R_neg": "gamma_R_neg", "lR_prime": "l_R",
        "AR_over_Ld": "A_R_over_Ld",
    },
}  # fmt: skip
_ONE_MINUS = {"t_P", "w_P0", "t_R"}


def _read_transcribed_csv(path: Path, group: str) -> dict:
    """The values of one group of a transcribed MMG CSV (:func:`rudderjax.io.read_mmg_csv`), by this module's names."""
    names = _CSV_SYMBOLS[group]
    values = read_mmg_csv(path, {group: names}).get(group, {})
    out = {names[symbol]: value for symbol, value in values.items() if symbol in names}
    return {k: 1.0 - v if k in _ONE_MINUS else v for k, v in out.items()}


def _section(doc, path, name, keys, *, csv_group=None):
    sec = doc.get(name, {})
    if not isinstance(sec, dict):
        raise InputError(f"{path}: key {name!r} must be a table ([{name}])")
    values = {}
    if "from" in sec:
        if not isinstance(sec["from"], str):
            raise InputError(f"{path}: key '{name}.from' must be a string")
        values.update(_read_transcribed_csv(resolve_path(sec["from"], path.parent), csv_group or name))
    allowed = set(keys) | {"from", "form", "A_R_over_Ld"}
    for key, value in sec.items():
        if key not in allowed:
            raise InputError(f"{path}: unknown key '{name}.{key}'")
        if key in ("from", "form"):
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise InputError(f"{path}: key '{name}.{key}' must be a finite number, got {value!r}")
        values[key] = float(value)
    missing = [k for k in keys if k not in values]
    if missing:
        raise InputError(f"{path}: missing key(s) {[f'{name}.{k}' for k in missing]}")
    return values


def _resolve(name_or_path) -> tuple[Path, str | None]:
    key = str(name_or_path)
    if key in _BUILTIN:
        file, ship = _BUILTIN[key]
        return _ships_dir() / file, ship
    path, _, ship = key.partition("#")
    return Path(path), ship or None


def load_manoeuvring_ship(name_or_path) -> ManoeuvringShip:
    """A built-in manoeuvring ship (``kvlcc2``, ``kvlcc2-model``, ``kcs-full``, ``kcs``) or one of an MMG data file.

    Every missing or malformed key raises :class:`rudderjax.io.InputError` naming the file and the key.
    """
    path, name = _resolve(name_or_path)
    if not path.is_file():
        raise InputError(f"{path}: no such MMG ship file (built-in: {', '.join(builtin_manoeuvring_ships())})")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    for key in doc:
        if key not in ("ships", "mass", "hull", "propeller", "rudder"):
            raise InputError(f"{path}: unknown key {key!r}")
    ships = doc.get("ships", {})
    if not isinstance(ships, dict) or not ships:
        raise InputError(f"{path}: missing table [ships.NAME]")
    if name is None:
        if len(ships) != 1:
            raise InputError(f"{path}: {len(ships)} ships in [ships]; name one as {path}#NAME ({', '.join(ships)})")
        name = next(iter(ships))
    if name not in ships:
        raise InputError(f"{path}: no ship {name!r} in [ships] ({', '.join(ships)})")
    entry = ships[name]
    for key in entry:
        if key not in _SHIP_KEYS:
            raise InputError(f"{path}: unknown key 'ships.{name}.{key}'")
    for key, kind in _SHIP_KEYS.items():
        value = entry.get(key)
        ok = isinstance(value, str) if kind is str else isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok:
            raise InputError(f"{path}: key 'ships.{name}.{key}' is missing or not a {kind.__name__}")
    ship_ref = entry["ship"]
    ship = load_ship(ship_ref if ship_ref in builtin_ships() else resolve_path(ship_ref, path.parent))
    form = doc.get("hull", {}).get("form", "v-r")
    if form not in _HULL_KEYS:
        raise InputError(f"{path}: key 'hull.form' must be one of {sorted(_HULL_KEYS)}, got {form!r}")
    hull = make_hull(form, _section(doc, path, "hull", _HULL_KEYS[form]))
    prop = _section(doc, path, "propeller", _PROPELLER_KEYS)
    rud = _section(doc, path, "rudder", _RUDDER_KEYS)
    mass = _section(doc, path, "mass", _MASS_KEYS)
    return _assemble(ship, entry, hull, prop, rud, mass, name=name, source=str(path))


def _assemble(ship: Ship, entry, hull, prop, rud, mass, *, name, source) -> ManoeuvringShip:
    rho, L, d = float(ship.rho), float(ship.L_pp), float(ship.T)
    m = rho * float(entry["volume"])
    x_G = float(entry["x_G"])
    q2, q4 = 0.5 * rho * L * L * d, 0.5 * rho * L**4 * d
    masses = MassProperties(
        m=as_real(m),
        x_G=as_real(x_G),
        I_zG=as_real(m * (mass["k_zz"] * L) ** 2),
        m_x=as_real(mass["m_x"] * q2),
        m_y=as_real(mass["m_y"] * q2),
        J_z=as_real(mass["J_z"] * q4),
    )
    A_R = rud.pop("A_R_over_Ld", None)
    A_R = float(ship.rudder.A_R) if A_R is None else A_R * L * d
    real = {k: as_real(v) for k, v in {**prop, **rud}.items()}
    return ManoeuvringShip(
        name=name,
        ship=ship,
        coefficients=select_coefficients(ship.coefficients),
        mass=masses,
        hull=hull,
        propeller=PropellerInteraction(**{k: real[k] for k in _PROPELLER_INTERACTION}),
        interaction=RudderInteraction(**{k: real[k] for k in _RUDDER_INTERACTION}),
        mmg_rudder=MMGRudder(A_R=as_real(A_R), **{k: real[k] for k in _MMG_RUDDER}),
        mmg_thrust=MMGThrust(**{k: real[k] for k in _MMG_THRUST}),
        U0=as_real(entry["approach_speed"]),
        max_rate=as_real(np.deg2rad(entry["rudder_rate_deg_s"])),
        source=source,
    )


def mmg_open_water(f_alpha: float, C_D0: float, base_csv, *, attached_deg: float = 40.0, separated_deg: float = 70.0):
    """An open-water table (alpha_deg, C_L, C_D, c_P on a 1-deg grid) whose normal force is the MMG rudder's.

    For |alpha| <= ``attached_deg`` the normal-force coefficient is the MMG one, C_N = f_alpha sin alpha,
    split into lift and drag along the inflow: C_L = C_N cos alpha, C_D = C_N sin alpha + C_D0. With that
    table the package's F_X, F_Y are the MMG normal force projected on the ship's axes (plus the profile
    drag C_D0). Beyond ``separated_deg`` (and astern) the table is ``base_csv`` (the KCS NACA 0018 table,
    separated flow and flow from behind); in between, a cos^2 blend. c_P is the base table's.
    Used to derive ``rudderjax/data/ships/kvlcc2_rudder_mmg.csv`` (tested equal).
    """
    base = read_numeric_csv(resolve_path(str(base_csv), None), required=["alpha_deg", "C_L", "C_D", "c_P"])
    a = np.arange(-180.0, 180.0, 1.0)
    CL_b, CD_b, cP_b = (np.interp(a, base["alpha_deg"], base[k], period=360.0) for k in ("C_L", "C_D", "c_P"))
    ar = np.deg2rad(a)
    C_N = f_alpha * np.sin(ar)
    CL_m, CD_m = C_N * np.cos(ar), C_N * np.sin(ar) + C_D0
    x = np.clip((np.abs(a) - attached_deg) / (separated_deg - attached_deg), 0.0, 1.0)
    w = np.cos(0.5 * np.pi * x) ** 2  # 1 attached, 0 separated
    return a, w * CL_m + (1 - w) * CL_b, w * CD_m + (1 - w) * CD_b, cP_b
