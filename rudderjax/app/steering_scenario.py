"""The steering scenario file (TOML), run by ``rudderjax steer --case FILE.toml --out DIR``.

Every section is optional; copy this and edit it (see ``docs/steering.md``)::

    [gear]                 # any SteeringGear field (SI), or these edge units; defaults: the ship's gear
    type = "ram"           # piston, rotary-vane, ram (default: the ship's)
    Q_max_kNm = 800.0      # also max_rate_deg_s, delta_band_deg, friction_rate_deg_s, stops_deg
    max_rate_deg_s = 2.5
    damping_model = "paper"  # or "thin-aerofoil" (default: the ship's)
    [motion]               # constant (default: the ship's reference point) or a history
    u = 4.63
    n = 0.71667            # or t = [...], u = [...], n = [...], v, r
    [order]                # a table: delta_deg[i] from t[i] on; or zigzag_deg = 10.0, half_period, n_orders, t_first
    t = [0.0, 2.0]
    delta_deg = [0.0, 20.0]
    [failure]              # none, frozen, half-pistons, oil-loss
    kind = "oil-loss"
    t_fail = 10.0
    [run]
    duration = 60.0        # s
    dt = 0.01              # s
    delta0_deg = 0.0       # default: the first ordered angle

Unknown sections or keys and malformed values are errors naming the file and the key
(:class:`rudderjax.InputError`).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..io import InputError
from ..ship import Ship
from ..steering import Failure, RudderOrder, ShipMotion, SteeringGear, failure, ship_gear, table_order, zigzag_order

__all__ = ["Scenario", "read_scenario", "build_scenario"]

SCENARIO_KEYS = {
    "gear": None,  # any SteeringGear field (checked by ship_gear), plus the unit-suffixed forms
    "motion": {"t", "u", "n", "v", "r"},
    "order": {"t", "delta_deg", "zigzag_deg", "half_period", "n_orders", "t_first"},
    "failure": {"kind", "t_fail"},
    "run": {"dt", "duration", "delta0_deg"},
}

# [gear] keys in degrees or kNm and the SteeringGear fields they set
_DEG_KEYS = {
    "max_rate_deg_s": "max_rate", "delta_band_deg": "delta_band", "friction_rate_deg_s": "friction_rate", "stops_deg": "stop",
}  # fmt: skip
_HARD_OVER_DEG = 35.0  # the largest order the stops are set beyond when neither ship nor scenario sets them


class Scenario(NamedTuple):
    """A scenario file's content as the inputs of :func:`rudderjax.steering.simulate` (SI, radians)."""

    gear_type: str
    gear: SteeringGear
    motion: ShipMotion
    order: RudderOrder
    failure_kind: str
    fail: Failure
    delta0: float
    dt: float
    n_steps: int


def read_scenario(path) -> dict:
    """Parse a scenario file and check its sections and keys; :class:`rudderjax.InputError` names the key."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    _check_scenario(doc, path)
    return doc


def _check_scenario(doc, path: Path):
    unknown = set(doc) - set(SCENARIO_KEYS)
    if unknown:
        raise InputError(f"{path}: unknown section(s) {sorted(unknown)}; sections are {sorted(SCENARIO_KEYS)}")
    for section, keys in SCENARIO_KEYS.items():
        sec = doc.get(section, {})
        if not isinstance(sec, dict):
            raise InputError(f"{path}: key {section!r} must be a table ([{section}])")
        if keys is not None and set(sec) - keys:
            raise InputError(f"{path}: unknown key(s) {sorted(f'{section}.{k}' for k in set(sec) - keys)}")
    if "motion" in doc and "t" in doc["motion"]:
        for k in ("u", "n"):
            if k not in doc["motion"]:
                raise InputError(f"{path}: missing key 'motion.{k}' (a motion history needs t, u and n)")
    order = doc.get("order", {})
    if order and "zigzag_deg" not in order and not {"t", "delta_deg"} <= set(order):
        raise InputError(f"{path}: [order] needs 'zigzag_deg' or both 't' and 'delta_deg'")


def build_scenario(ship: Ship, doc: dict) -> Scenario:
    """The simulation inputs of a checked scenario (:func:`read_scenario`) for ``ship``.

    Raises:
        ValueError, TypeError, KeyError: a malformed value (the caller names the file).
    """
    order = _scenario_order(doc.get("order", {"t": [0.0], "delta_deg": [0.0]}))
    gear_type, gear = _scenario_gear(ship, doc.get("gear", {}), float(np.max(np.abs(np.rad2deg(np.asarray(order.delta))))))
    motion = _scenario_motion(ship, doc.get("motion", {}))
    fd = doc.get("failure", {})
    fail = failure(fd.get("kind", "none"), fd.get("t_fail", 0.0))
    rd = doc.get("run", {})
    dt, duration = float(rd.get("dt", 0.01)), float(rd.get("duration", 60.0))
    delta0 = math.radians(float(rd.get("delta0_deg", float(np.rad2deg(np.asarray(order.delta[0]))))))
    return Scenario(gear_type, gear, motion, order, fd.get("kind", "none"), fail, delta0, dt, int(round(duration / dt)))


def _scenario_gear(ship: Ship, section: dict, max_order_deg: float) -> tuple[str, SteeringGear]:
    """The ship's gear with the scenario's [gear] on top. The stops: the scenario's, else the ship's, else
    2 deg beyond the largest order (hard over, 35 deg, or the scenario's largest if that is beyond)."""
    gd = dict(section)
    gear_type = gd.pop("type", None)
    damping_model = gd.pop("damping_model", None)
    overrides = {}
    for k, v in gd.items():
        if k == "Q_max_kNm":
            overrides["Q_max"] = 1e3 * float(v)
        elif k in _DEG_KEYS:
            overrides[_DEG_KEYS[k]] = math.radians(float(v))
        else:
            overrides[k] = float(v)
    if "stop" not in overrides and "stops_deg" not in dict(ship.steering) and max_order_deg > _HARD_OVER_DEG:
        overrides["stop"] = math.radians(max_order_deg + 2.0)
    gear = ship_gear(ship, gear_type, damping_model=damping_model, **overrides)
    return gear.gear, gear


def _scenario_motion(ship: Ship, md: dict) -> ShipMotion:
    if "t" in md:
        return ShipMotion.history(md["t"], u=md["u"], n=md["n"], v=md.get("v", 0.0), r=md.get("r", 0.0))
    return ShipMotion.constant(
        u=md.get("u", float(ship.u_ref)), n=md.get("n", float(ship.n_ref)), v=md.get("v", 0.0), r=md.get("r", 0.0)
    )


def _scenario_order(od: dict) -> RudderOrder:
    if "zigzag_deg" in od:
        return zigzag_order(
            od["zigzag_deg"],
            half_period=od.get("half_period", 25.0),
            n_orders=od.get("n_orders", 5),
            t_first=od.get("t_first", 1.0),
        )
    return table_order(od["t"], od["delta_deg"])
