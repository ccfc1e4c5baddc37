"""Open-water characteristics of the rudder over 360 deg: C_L(alpha), C_D(alpha), c_P(alpha).

Periodic tables over the inflow angle alpha (2.3). Sign conventions: C_L is odd in alpha for a
symmetric section and positive for 0 < alpha < 90 deg (then lift pushes the rudder to starboard
when it meets the flow from ahead with the trailing edge to port); C_D >= 0; c_P is the distance
of the centre of pressure *aft of the rudder stock* in chord lengths, so that (2.9)
F_Q = c_P c F_Y is restoring (acts to reduce delta) when c_P > 0.

The built-in KCS table (``kcs_rudder_naca0018_ar18.csv``) is derived from section data by
``scripts/derive_open_water.py``: see docs/data.md, "Open-water characteristics". It puts the stock at
25 % of the chord from the leading edge, and its c_P comes from NACA 0015 moment data, a substitute.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .io import InputError, read_numeric_csv
from .tables import Table

__all__ = ["OpenWater", "load_open_water", "builtin_open_water_path", "with_suction_loss"]


class OpenWater(eqx.Module):
    """C_L, C_D and c_P of the rudder in open water as functions of alpha [rad]."""

    C_L: Table
    C_D: Table
    c_P: Table
    name: str = eqx.field(static=True, default="custom")

    def mirrored(self) -> OpenWater:
        """Appendix 2: C_L,SS(alpha) = -C_L,PS(-alpha), C_D,SS(alpha) = C_D,PS(-alpha), c_P likewise even."""
        return OpenWater(
            C_L=self.C_L.mirrored(odd=True),
            C_D=self.C_D.mirrored(),
            c_P=self.c_P.mirrored(),
            name=self.name + ":mirrored",
        )


def with_suction_loss(C_L, C_D, alpha, s):
    """C_L, C_D of a rudder that develops only the share 1 - s of the open-water leading-edge suction.

    In the rudder's chord axes the open-water force has the normal coefficient C_N = C_L cos alpha +
    C_D sin alpha and the tangential (forward along the chord) C_T = C_L sin alpha - C_D cos alpha, whose
    C_L sin alpha is the leading-edge suction. A rudder that loses the share s of it (a horn rudder's
    movable part behind the horn's gap, a separated leading edge at model-scale Reynolds numbers) keeps
    C_N and has C_T - s C_L sin alpha; back in the inflow's axes

        C_L' = C_L (1 - s sin^2 alpha),    C_D' = C_D + s C_L sin alpha cos alpha.

    s = 0 is the table as it is (exactly); s = 1 a force normal to the chord, as on a flat plate. Both
    stay odd and even in alpha as C_L and C_D are, and periodic.
    """
    sin, cos = jnp.sin(alpha), jnp.cos(alpha)
    return C_L * (1.0 - s * sin * sin), C_D + s * C_L * sin * cos


def builtin_open_water_path() -> Path:
    return Path(str(resources.files("rudderjax") / "data" / "kcs_rudder_naca0018_ar18.csv"))


def load_open_water(path) -> OpenWater:
    """Read an open-water CSV with columns ``alpha_deg,C_L,C_D,c_P`` covering -180..180 deg."""
    path = Path(path)
    t = read_numeric_csv(path, required=["alpha_deg", "C_L", "C_D", "c_P"])
    a = t["alpha_deg"]
    if a.min() > -180.0 + 1e-9 or a.max() < 179.0 - 1e-9:
        raise InputError(f"{path}: column 'alpha_deg' must cover the whole circle -180..180 deg, got {a.min()}..{a.max()}")
    if a.max() - a.min() > 360.0 + 1e-9:
        raise InputError(f"{path}: column 'alpha_deg' spans more than 360 deg")
    if np.any(t["C_D"] < 0):
        i = int(np.argmax(t["C_D"] < 0))
        raise InputError(f"{path}: column 'C_D' is negative at alpha_deg = {a[i]:g}")
    try:
        return OpenWater(
            C_L=Table.from_degrees(a, t["C_L"], name=f"{path}: C_L"),
            C_D=Table.from_degrees(a, t["C_D"], name=f"{path}: C_D"),
            c_P=Table.from_degrees(a, t["c_P"], name=f"{path}: c_P"),
            name=path.name,
        )
    except ValueError as e:
        raise InputError(str(e)) from None
