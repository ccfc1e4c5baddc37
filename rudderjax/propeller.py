"""Propeller thrust coefficient C_T(eps) over the full -180..180 deg range, and thrust, eq. (4.1).

The paper writes the thrust with the loading angle eps (4.2) instead of the advance ratio J, so that
nothing is infinite when n crosses zero:

    T_P = 0.7^2/8 pi^3 rho n^2 D_P^4 C_T(eps) (1 + tan^2 eps)                     (4.1)
        = pi/8 rho D_P^2 C_T(eps) [(0.7 pi n D_P)^2 + ((1 - w_T) u)^2]

which is exactly the four-quadrant C_T* of the Wageningen B-series (Roddy, Hess & Faller 2006) with
its hydrodynamic pitch angle beta = eps; and 8 K_T/(pi J^2) = C_T/sin^2 eps (9.3).

The paper's assumption C_T(+-90 deg) = 0
----------------------------------------
The momentum-theory inflow of the paper assumes C_T(+-90 deg) = 0 (9.10)-(9.11): a propeller at
n = 0 adds no jet. A real propeller at n = 0 has a drag, C_T*(+-90 deg) = -0.85 for the B5-75. Every
curve is therefore split into the inflow curve C_T (``curve(eps)``) and a drag part:

    C_T,total(eps) = C_T(eps) + C_drag(sign eps) w(eps),   C_drag(+-) = C_T,total(+-90 deg)

with a weight w that is 1 at +-90 deg and a function of sin^2(eps) (so periodic and even about the
n = 0 axis). The form is a ship option (``[propeller] drag_correction``, :data:`DRAG_FORMS`):

* ``"sin8"`` (default): w = sin^8(eps). Below 2e-4 for |eps| < 20 deg and |eps| > 160 deg, so the inflow
  curve is the measured one there to 2e-4 of C_drag, but 0.32 at 60 deg and 0.61 at 70 deg: in the
  windmilling part of quadrant 1 and near n = 0 in quadrants 2 and 4 it changes u_R by 5-45 %
  (docs/data.md, "What the correction changes").
* ``"window"`` (or ``"window:W"``, W in deg, default 30): w = smoothstep((sin^2 eps - cos^2 W) / sin^2 W),
  a C^1 window that is exactly 0 for |eps| <= 90 - W and |eps| >= 90 + W: the inflow curve is the measured
  one outside W of n = 0, and the correction is confined to where the paper's assumption needs it.
* ``"none"``: w = 0, the inflow uses the measured curve. C_T(+-90 deg) != 0 then, so the limits
  (4.14)/(9.25)/(9.31)/(9.49) do not hold and u_R jumps where n changes sign (quadrant 1 uses C_T,
  quadrant 2 |C_T|): for comparison only.

The inflow uses ``curve(eps)``, the thrust (4.1) uses ``curve.total(eps)`` (what a dynamometer
measures, needed for the thrust identity), which is the measured curve whatever the form. A sin^2
weight (the share V_A^2/V_r^2 of the dynamic pressure, the natural form of a locked-rotor drag) was
tried first and rejected: it adds 0.85 sin^2(eps) to the loading everywhere and raises the
first-quadrant u_R at the approach point by 8 % over the MMG formula the default K_m comes from.
"""

from __future__ import annotations

import csv
import math
import re
from importlib import resources
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .kinematics import loading_angle
from .tables import Table

__all__ = [
    "DRAG_FORMS",
    "drag_weight",
    "ThrustCurve",
    "wageningen_series",
    "wageningen_ct_star",
    "wageningen_curve",
    "curve_from_eps_table",
    "curve_from_kt_table",
    "load_thrust_curve",
    "thrust",
]

_EPS_GRID_DEG = np.arange(-180.0, 180.0, 0.5)


DRAG_POWER = 8  # the exponent of the "sin8" correction, sin^DRAG_POWER(eps)

#: The forms of the n = 0 correction (module docstring); ``"window:W"`` gives the window's half-width W [deg].
DRAG_FORMS = ("sin8", "window", "none")
_WINDOW_DEG = 30.0


def _window_half_width(form: str) -> float | None:
    """The window's half-width [deg] of a ``"window"`` / ``"window:W"`` form, None for the other forms."""
    if form == "window":
        return _WINDOW_DEG
    if form.startswith("window:"):
        try:
            width = float(form.split(":", 1)[1])
        except ValueError:
            width = float("nan")
        if not 0.0 < width <= 90.0:
            raise ValueError(f"drag correction {form!r}: the window's half-width must be in (0, 90] deg")
        return width
    if form not in DRAG_FORMS:
        raise ValueError(f"drag correction must be one of {', '.join(DRAG_FORMS)} or 'window:W' (W in deg), got {form!r}")
    return None


def drag_weight(eps, form: str = "sin8", *, xp=jnp):
    """The weight w(eps) [-] of the n = 0 correction C_drag w(eps) (module docstring); ``eps`` in rad.

    ``form`` is one of :data:`DRAG_FORMS` or ``"window:W"``; ``xp`` is ``jax.numpy`` (default) or ``numpy``.
    """
    width = _window_half_width(form)
    if form == "none":
        return xp.zeros_like(xp.asarray(eps, dtype=float))
    if width is None:  # sin8, written as before so that its numbers are unchanged
        return xp.sin(eps) ** DRAG_POWER
    c2 = math.cos(math.radians(width)) ** 2
    x = xp.clip((xp.sin(eps) ** 2 - c2) / (1.0 - c2), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)  # smoothstep: C^1, 0 at the window's edges, 1 with zero slope at n = 0


class ThrustCurve(eqx.Module):
    """C_T(eps) as a periodic table, with the n = 0 correction kept apart (see the module docstring).

    Attributes:
        jet: Table of the inflow C_T(eps), zero at eps = +-90 deg (unless ``drag`` is "none").
        drag_ahead: C_drag for eps > 0 (ship moving ahead), = C_T,total(+90 deg).
        drag_astern: C_drag for eps < 0, = C_T,total(-90 deg).
        name: where the curve came from (static, for reports).
        drag: the form of the n = 0 correction, one of :data:`DRAG_FORMS` or "window:W" (static).
    """

    jet: Table
    drag_ahead: jnp.ndarray
    drag_astern: jnp.ndarray
    name: str = eqx.field(static=True, default="custom")
    drag: str = eqx.field(static=True, default="sin8")

    def __call__(self, eps, *, xp=jnp):
        """Jet part C_T(eps) used by the inflow (4.4)-(4.13); ``eps`` in rad; ``xp``: as :func:`drag_weight`."""
        return self.jet(eps, xp=xp)

    def total(self, eps, *, xp=jnp):
        """Total C_T(eps) including the locked-propeller drag, used for the thrust (4.1): the measured curve.

        ``xp``: ``jax.numpy`` (default) or ``numpy`` (no JAX: how a curve is built from a proxy when a ship is read).
        """
        if self.drag == "none":
            return self.jet(eps, xp=xp)
        drag = xp.where(xp.sin(eps) >= 0, self.drag_ahead, self.drag_astern)
        return self.jet(eps, xp=xp) + drag * drag_weight(eps, self.drag, xp=xp)


def thrust(curve: ThrustCurve, u, n, *, rho, D_P, w_T=0.0):
    """Propeller thrust T_P [N], eq. (4.1), written without tan(eps) so that n = 0 is finite.

    Args:
        curve: the propeller's thrust curve (its total C_T is used).
        u: surge velocity [m/s]; n: propeller rate [1/s]; rho: water density [kg/m^3];
        D_P: propeller diameter [m]; w_T: wake factor for the thrust [-].
    """
    u_P = (1.0 - w_T) * u
    n_D = 0.7 * jnp.pi * n * D_P
    eps = loading_angle(u, n, D_P=D_P, w_T=w_T)
    return jnp.pi / 8.0 * rho * D_P**2 * curve.total(eps) * (n_D**2 + u_P**2)


# --------------------------------------------------------------------------------------------
# Wageningen B-series, four quadrants (Roddy, Hess & Faller 2006, via ShipSIM; package data)


def _wageningen_rows():
    path = resources.files("rudderjax") / "data" / "wageningen-b-4q" / "wageningen_b_4q_fourier_roddy2006.csv"
    with path.open() as fh:
        return list(csv.DictReader(fh))


def wageningen_series() -> list[tuple[str, float]]:
    """The (series, P/D) pairs available as built-in curves."""
    seen = []
    for row in _wageningen_rows():
        key = (row["series"], float(row["P_D"]))
        if key not in seen:
            seen.append(key)
    return seen


def wageningen_ct_star(series: str, P_D: float, beta_rad) -> np.ndarray:
    """C_T*(beta) of the Wageningen B-series: (1/100) sum_k A_T(k) cos k beta + B_T(k) sin k beta."""
    rows = [r for r in _wageningen_rows() if r["series"] == series and np.isclose(float(r["P_D"]), P_D)]
    if not rows:
        avail = ", ".join(f"{s}:{p:g}" for s, p in wageningen_series())
        raise ValueError(f"no Wageningen B-series curve {series} P/D={P_D:g}; available: {avail}")
    k = np.array([int(r["k"]) for r in rows])
    a = np.array([float(r["A_T"]) for r in rows])
    b = np.array([float(r["B_T"]) for r in rows])
    beta = np.asarray(beta_rad, dtype=float)[..., None]
    return (a * np.cos(k * beta) + b * np.sin(k * beta)).sum(-1) / 100.0


def _split(eps_deg, ct_total, name, drag_form="sin8") -> ThrustCurve:
    eps = np.deg2rad(eps_deg)
    drag_ahead = float(np.interp(90.0, eps_deg, ct_total))
    drag_astern = float(np.interp(-90.0, eps_deg, ct_total))
    drag = np.where(np.sin(eps) >= 0, drag_ahead, drag_astern)
    jet = ct_total - drag * drag_weight(eps, drag_form, xp=np)
    return ThrustCurve(
        jet=Table.from_degrees(eps_deg, jet, name=name),
        drag_ahead=np.asarray(drag_ahead),
        drag_astern=np.asarray(drag_astern),
        name=name,
        drag=drag_form,
    )


def wageningen_curve(series: str = "B5-75", P_D: float = 1.0, *, drag: str = "sin8") -> ThrustCurve:
    """Built-in four-quadrant curve of a Wageningen B-series propeller, tabulated every 0.5 deg.

    ``drag``: the form of the n = 0 correction (:data:`DRAG_FORMS`, module docstring).
    """
    ct = wageningen_ct_star(series, P_D, np.deg2rad(_EPS_GRID_DEG))
    return _split(_EPS_GRID_DEG, ct, f"wageningen:{series}:{P_D:g}", drag)


def curve_from_eps_table(eps_deg, C_T, *, name="table", drag: str = "sin8") -> ThrustCurve:
    """A user curve given as total C_T over eps [deg] covering the whole -180..180 range (``drag``: as
    :func:`wageningen_curve`)."""
    eps_deg = np.asarray(eps_deg, float)
    C_T = np.asarray(C_T, float)
    if eps_deg.min() > -180.0 + 1e-9 or eps_deg.max() < 180.0 - 1e-9:
        # A periodic table needs the whole circle; a partial one would silently wrap.
        raise ValueError(f"{name}: eps_deg must cover -180..180 deg, got {eps_deg.min()}..{eps_deg.max()}")
    return _split(eps_deg, C_T, name, drag)


def curve_from_kt_table(
    J, K_T, *, proxy: ThrustCurve, taper_deg: float = 30.0, name="kt-table", drag: str = "sin8"
) -> ThrustCurve:
    """A first-quadrant K_T(J) table turned into C_T(eps) and continued to four quadrants by a proxy.

    In the table's range, C_T = 8 K_T / (pi (J^2 + (0.7 pi)^2)) at eps = arctan(J / (0.7 pi))
    (from (4.1) with w_T = 0 and J = u_P/(nD)). Outside it the proxy's curve is used, plus the
    table-minus-proxy difference at the nearer end of the table, faded to zero with a cos^2 taper
    over ``taper_deg`` so that the curve is continuous; the difference is zero beyond the taper
    (in particular at +-90 deg and in quadrants 2 and 3). ``drag``: as :func:`wageningen_curve` (the
    proxy's own form does not matter: its total, the measured curve, is used).
    """
    J = np.asarray(J, float)
    K_T = np.asarray(K_T, float)
    if J.ndim != 1 or J.size < 2 or np.any(J < 0):
        raise ValueError(f"{name}: J must be a 1-D table of non-negative advance ratios")
    order = np.argsort(J, kind="stable")
    J, K_T = J[order], K_T[order]
    # Repeated J (the KP505 table has two rows at J = 0.70): average them rather than pick one.
    uJ, inv = np.unique(J, return_inverse=True)
    uK = np.bincount(inv, weights=K_T) / np.bincount(inv)
    eps_tab = np.rad2deg(np.arctan(uJ / (0.7 * np.pi)))
    ct_tab = 8.0 * uK / (np.pi * (uJ**2 + (0.7 * np.pi) ** 2))
    eps = _EPS_GRID_DEG
    # in NumPy: reading a ship runs no small eager JAX programs (each lowered, or fetched from the cache, per run)
    ct_proxy = proxy.total(np.deg2rad(eps), xp=np)
    ct_proxy_tab = proxy.total(np.deg2rad(eps_tab), xp=np)
    diff_tab = ct_tab - ct_proxy_tab
    lo, hi = eps_tab[0], eps_tab[-1]
    diff = np.interp(eps, eps_tab, diff_tab)
    below = eps < lo
    above = eps > hi
    t_lo = np.clip((lo - eps) / taper_deg, 0.0, 1.0)
    t_hi = np.clip((eps - hi) / taper_deg, 0.0, 1.0)
    diff = np.where(below, diff_tab[0] * np.cos(0.5 * np.pi * t_lo) ** 2, diff)
    diff = np.where(above, diff_tab[-1] * np.cos(0.5 * np.pi * t_hi) ** 2, diff)
    return _split(eps, ct_proxy + diff, f"{name}+{proxy.name}", drag)


_WAGENINGEN_RE = re.compile(r"^wageningen:(?P<series>B\d-\d+):(?P<pd>[0-9.]+)$")


def load_thrust_curve(spec: str, *, base_dir: Path | None = None, proxy: str | None = None, drag: str = "sin8") -> ThrustCurve:
    """Resolve a curve spec: ``"wageningen:B5-75:1.0"``, or a CSV path (relative to ``base_dir``).

    A CSV with columns ``eps_deg,C_T`` is a four-quadrant table; one with ``J,KT`` (or ``J,K_T``, ``J,Kt``)
    is a first-quadrant open-water table continued by ``proxy`` (a Wageningen spec). ``drag``: the form of
    the n = 0 correction (:data:`DRAG_FORMS` or "window:W").
    """
    _window_half_width(drag)  # a malformed form is an error before any file is read
    m = _WAGENINGEN_RE.match(spec.strip())
    if m:
        return wageningen_curve(m["series"], float(m["pd"]), drag=drag)
    if spec.startswith("wageningen"):
        raise ValueError(f"malformed curve name {spec!r}; expected e.g. 'wageningen:B5-75:1.0'")
    from .io import read_numeric_csv, resolve_path

    path = resolve_path(spec, base_dir)

    table = read_numeric_csv(path, required=None)
    cols = set(table)
    if {"eps_deg", "C_T"} <= cols:
        return curve_from_eps_table(table["eps_deg"], table["C_T"], name=path.name, drag=drag)
    kt_col = next((c for c in ("KT", "K_T", "Kt") if c in cols), None)
    if "J" in cols and kt_col:
        if proxy is None:
            raise ValueError(f"{path}: a K_T(J) table needs a four-quadrant proxy (C_T_proxy = 'wageningen:...')")
        return curve_from_kt_table(table["J"], table[kt_col], proxy=load_thrust_curve(proxy), name=path.name, drag=drag)
    raise ValueError(f"{path}: expected columns 'eps_deg,C_T' or 'J,KT', found {sorted(cols)}")
