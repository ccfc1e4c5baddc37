"""A ship's steering gear: its ship file's ``[steering]`` section (the paper's "equipment file", sec. 5.3.2),
or, where the file says nothing, the KCS gear of sec. 5.3.3 Froude-scaled to the ship, with a note that says so.

``[steering]`` keys (ship file, :mod:`rudderjax.ship`): ``gear`` (piston, rotary-vane, ram), ``Q_max`` [N m]
or ``Q_max_kNm``, ``max_rate_deg_s``, ``m_rudder`` [kg] and ``r_stock`` [m] or ``inertia`` [kg m^2],
``added_inertia`` [kg m^2], ``damping`` ("thin-aerofoil", "paper" or the pitch damping C_q),
``linear_damping`` [N m s/rad], ``friction_arm`` [m], ``stops_deg``. A key it leaves out takes the
Froude-scaled KCS value, and :func:`gear_source` lists it. The servo's numerics (``tau``, ``delta_band``,
``friction_rate``, ``torque_width``) are not ship data: they always come from :func:`default_gear`.
"""

from __future__ import annotations

import math

from ..ship import Ship
from .gear import SteeringGear, default_gear

__all__ = ["ship_gear", "gear_source", "gear_record"]

_NUMERICS = ("tau", "delta_band", "friction_rate", "torque_width")


def _section_fields(spec: dict) -> tuple[dict, str]:
    """The :class:`SteeringGear` fields a ``[steering]`` section sets, and its damping setting."""
    fields = {}
    if "Q_max" in spec:
        fields["Q_max"] = spec["Q_max"]
    if "Q_max_kNm" in spec:
        fields["Q_max"] = 1e3 * spec["Q_max_kNm"]
    if "max_rate_deg_s" in spec:
        fields["max_rate"] = math.radians(spec["max_rate_deg_s"])
    if "inertia" in spec:  # given directly: recorded as a mass of I kg at a radius of 1 m
        fields["m_rudder"], fields["r_stock"] = spec["inertia"], 1.0
    for key in ("m_rudder", "r_stock", "added_inertia", "friction_arm"):
        if key in spec:
            fields[key] = spec[key]
    if "linear_damping" in spec:
        fields["damping"] = spec["linear_damping"]
    if "stops_deg" in spec:
        fields["stop"] = math.radians(spec["stops_deg"])
    damping = spec.get("damping", "thin-aerofoil")
    if not isinstance(damping, str):
        fields["pitch_damping"], damping = float(damping), "thin-aerofoil"
    return fields, damping


def ship_gear(ship: Ship, gear: str | None = None, *, damping_model: str | None = None, **overrides) -> SteeringGear:
    """The ship's steering gear: its ``[steering]`` section, the Froude-scaled KCS gear for what it leaves out.

    Args:
        ship: a :class:`rudderjax.Ship` (its ``steering`` holds the section; empty: all assumed).
        gear: a gear type replacing the section's ``gear`` (piston, rotary-vane, ram).
        damping_model: "thin-aerofoil" or "paper", replacing the section's ``damping``, ``linear_damping``
            and ``friction_arm``.
        overrides: :class:`SteeringGear` fields (SI, radians) replacing the section's values.
    """
    spec = dict(ship.steering)
    fields, damping = _section_fields(spec)
    if damping_model is not None:  # asked for: it replaces the section's damping, friction included
        damping = damping_model
        fields = {k: v for k, v in fields.items() if k not in ("pitch_damping", "damping", "friction_arm")}
    fields.update(overrides)
    return default_gear(gear or spec.get("gear", "piston"), ship=ship, damping_model=damping, **fields)


def gear_source(ship: Ship) -> str:
    """Where the gear of :func:`ship_gear` comes from, in words: the keys the ship file gives and those assumed."""
    spec = dict(ship.steering)
    L = float(ship.L_pp)
    scaled = "the KCS gear of sec. 5.3.3" + ("" if math.isclose(L, 230.0) else f" Froude-scaled from L_pp = 230 m to {L:g} m")
    if not spec:
        return (
            f"assumed: {scaled} (piston, 1000 kNm at full scale, 65 deg in 28 s, I = 96,752 kg m^2 at full scale, "
            f"thin-aerofoil pitch damping, stops at 37 deg): the ship file {ship.source} has no [steering] section"
        )
    missing = [k for k in ("gear", "max_rate_deg_s", "damping", "stops_deg") if k not in spec]
    if not {"Q_max", "Q_max_kNm"} & set(spec):
        missing.append("Q_max")
    if "inertia" not in spec:
        missing += [k for k in ("m_rudder", "r_stock") if k not in spec]
    note = f"[steering] of {ship.source}: {', '.join(sorted(spec))}"
    if missing:
        note += f"; assumed: {', '.join(missing)}"
    return note + f"; from {scaled}: " + ("these and " if missing else "") + f"the servo numerics {', '.join(_NUMERICS)}"


def gear_record(gear: SteeringGear, ship: Ship, *, torque_unit: tuple[str, float] = ("kNm", 1e3)) -> dict:
    """Every gear and rudder parameter a run uses, for ``result.json`` (edge units: deg, s; torques in
    ``torque_unit`` = (name, N m per unit), e.g. ("kNm", 1e3) or ("Nm", 1.0))."""
    unit, per = torque_unit
    deg = math.degrees
    f = gear.fields()
    return {
        "gear": gear.gear,
        "cos_power": float(gear.cos_power),
        f"Q_max_{unit}": f["Q_max"] / per,
        "max_rate_deg_s": deg(f["max_rate"]),
        "m_rudder_kg": f["m_rudder"],
        "r_stock_m": f["r_stock"],
        "added_inertia_kg_m2": f["added_inertia"],
        "inertia_kg_m2": float(gear.inertia),
        "damping_model": gear.damping_model,
        "pitch_damping_C_q": f["pitch_damping"],
        "linear_damping_Nm_s_per_rad": f["damping"],
        "friction_arm_m": f["friction_arm"],
        "friction_rate_deg_s": deg(f["friction_rate"]),
        "tau_s": f["tau"],
        "delta_band_deg": deg(f["delta_band"]),
        "torque_width": f["torque_width"],
        "stops_deg": deg(f["stop"]),
        "rudder": {
            "A_R_m2": float(ship.rudder.A_R),
            "chord_m": float(ship.rudder.chord),
            "height_m": float(ship.rudder.height),
            "rho_kg_m3": float(ship.rho),
        },
    }
