"""The grid of a force map: its axes [deg], its outputs, and the operating point of every grid point.

The axes are ukc x delta x eps* x beta x gamma. The operating point (u, v, r, n) of a grid point depends
on (eps*, beta, gamma) only, through :func:`grid_points` at one reference speed V_ref
(:func:`reference_speed`): U_s = V_ref sin(eps*), 0.7 pi n D_P = V_ref cos(eps*), u = U_s cos(beta),
v = -U_s sin(beta), r = 2 u tan(gamma) / L_pp, so that V_ref^2 = u^2 + v^2 + (0.7 pi n D_P)^2 over the
grid; at beta = gamma = 0 this is the paper's eps* (4.3). The dataset also records the paper's own eps*
(4.3), beta (2.1) and gamma (2.2) of every point.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..kinematics import apparent_loading_angle, drift_angle, yaw_angle
from ..ship import Ship

__all__ = [
    "reference_speed",
    "grid_points",
    "OUTPUTS",
    "AXES",
    "AXIS_ATTRS",
    "NONDIMENSIONAL",
    "grid_axes",
    "grid_size",
    "check_outputs",
    "grid_kinematics",
    "operating_points",
    "nondimensional",
]


def reference_speed(ship: Ship) -> float:
    """V_ref = sqrt(u_ref^2 + (0.7 pi n_ref D_P)^2) [m/s] of the ship's reference point (u_ref, n_ref)."""
    return float(np.hypot(ship.u_ref, 0.7 * np.pi * ship.n_ref * ship.propeller.D_P))


def grid_points(ship: Ship, eps_star, beta, gamma, V_ref):
    """(u [m/s], v [m/s], r [rad/s], n [1/s]) of grid angles (broadcasting), as the module docstring defines them.

    Args:
        ship: the ship (its L_pp [m] and propeller diameter D_P [m]).
        eps_star: loading angle of the grid [rad]: U_s = V_ref sin, 0.7 pi n D_P = V_ref cos (eq. (4.3) at beta = 0).
        beta: drift angle of the grid [rad]: u = U_s cos, v = -U_s sin (eq. (2.1) for U_s > 0).
        gamma: yaw angle of the grid [rad]: r = 2 u tan / L_pp (eq. (2.2) for u > 0).
        V_ref: reference speed [m/s], e.g. :func:`reference_speed`.
    """
    U_s = V_ref * jnp.sin(eps_star)
    u = U_s * jnp.cos(beta)
    v = -U_s * jnp.sin(beta)
    r = 2.0 * u * jnp.tan(gamma) / ship.L_pp
    n = V_ref * jnp.cos(eps_star) / (0.7 * jnp.pi * ship.propeller.D_P)
    return u, v, r, n


OUTPUTS = {
    "F_X": ("N", "longitudinal rudder force (x forward)"),
    "F_Y": ("N", "lateral rudder force (y starboard)"),
    "F_Q": ("N m", "rudder torque about the stock (positive reduces delta)"),
    "u_R": ("m/s", "longitudinal inflow to the rudder (lateral-force coefficient set)"),
    "v_R": ("m/s", "lateral inflow to the rudder (lateral-force coefficient set)"),
    "alpha": ("degree", "inflow angle, eq. (2.3), wrapped to [-180, 180)"),
    "beta_R": ("degree", "drift angle at the rudder, eq. (2.5)"),
}
# The force coefficients of a map: name -> (force, extra length in the scale, long name); eq. (2.7)-(2.9) scaled
# by the dynamic pressure of the reference speed, 1/2 rho A_R V_ref^2 (times the mean chord for the torque).
NONDIMENSIONAL = {
    "C_X": ("F_X", False, "longitudinal force coefficient F_X / (1/2 rho A_R V_ref^2)"),
    "C_Y": ("F_Y", False, "lateral force coefficient F_Y / (1/2 rho A_R V_ref^2)"),
    "C_Q": ("F_Q", True, "torque coefficient F_Q / (1/2 rho A_R c V_ref^2)"),
}
AXES = ("ukc", "delta", "eps_star", "beta", "gamma")
# the range of each angle axis [deg] (the arctan of the paper covers [-180, 180]); gamma is open at +-90
_ANGLE_RANGE = {"delta": 180.0, "eps_star": 180.0, "beta": 180.0}
AXIS_ATTRS = {
    "ukc": ("1", "under-keel clearance, fraction of draft"),
    "delta": ("degree", "rudder angle (positive: trailing edge to port)"),
    "eps_star": ("degree", "loading angle of the grid: U_s = V_ref sin, 0.7 pi n D_P = V_ref cos (eq. (4.3) at beta = 0)"),
    "beta": ("degree", "drift angle of the grid: u = U_s cos, v = -U_s sin (eq. (2.1) for U_s > 0)"),
    "gamma": ("degree", "yaw angle of the grid: r = 2 u tan / L_pp (eq. (2.2) for u > 0)"),
}


def check_outputs(outputs) -> tuple[str, ...]:
    """The requested outputs as a tuple; an error names any that is not one of :data:`OUTPUTS`."""
    outputs = tuple(outputs)
    unknown = set(outputs) - set(OUTPUTS)
    if unknown:
        raise ValueError(f"unknown outputs {sorted(unknown)}; choose from {list(OUTPUTS)}")
    if not outputs:
        raise ValueError(f"outputs is empty; name at least one of {list(OUTPUTS)}")
    return outputs


def grid_axes(*, ukc, delta, eps_star, beta, gamma) -> dict[str, np.ndarray]:
    """The five axes (ukc [-], angles [deg]) as finite 1-D float arrays, in the order of :data:`AXES`.

    Args:
        ukc: under-keel clearance(s), fraction of draft (None: 1.0).
        delta, eps_star, beta, gamma: scalars or 1-D arrays [deg]; |gamma| < 90 deg.
    """
    axes = {
        "ukc": np.atleast_1d(np.asarray(1.0 if ukc is None else ukc, float)),
        "delta": np.atleast_1d(np.asarray(delta, float)),
        "eps_star": np.atleast_1d(np.asarray(eps_star, float)),
        "beta": np.atleast_1d(np.asarray(beta, float)),
        "gamma": np.atleast_1d(np.asarray(gamma, float)),
    }
    for name, a in axes.items():
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"axis {name!r} must be a finite scalar or 1-D array")
        values, counts = np.unique(a, return_counts=True)
        if np.any(counts > 1):
            raise ValueError(f"axis {name!r} has repeated values {values[counts > 1].tolist()}; each value once")
        limit = _ANGLE_RANGE.get(name)
        if limit is not None and np.any(np.abs(a) > limit + 1e-9):
            raise ValueError(f"axis {name!r} must lie in [-{limit:g}, {limit:g}] deg, got {a.min():g}..{a.max():g}")
    if np.any(axes["ukc"] <= 0):
        raise ValueError(f"axis 'ukc' must be > 0 (a fraction of the draft), got {axes['ukc'].tolist()}")
    if np.any(np.abs(axes["gamma"]) >= 90.0):
        raise ValueError("gamma must lie in (-90, 90) deg (r = 2 u tan(gamma) / L_pp)")
    return axes


def grid_size(axes: dict) -> int:
    """Points of the grid (the product of the axis lengths)."""
    return int(np.prod([np.asarray(a).size for a in axes.values()], dtype=object))


@jax.jit
def _grid_kinematics(ship, e, b, g, V):
    """(u, v, r, n) of the grid angles [rad] and the paper's eps* (4.3), beta (2.1), gamma (2.2) [deg]."""
    u, v, r, n = grid_points(ship, e, b, g, V)
    n = jnp.broadcast_to(n, u.shape)
    es = apparent_loading_angle(u, n, D_P=ship.propeller.D_P)
    return u, v, r, n, *(jnp.rad2deg(a) for a in (es, drift_angle(u, v), yaw_angle(u, r, L_pp=ship.L_pp)))


def grid_kinematics(ship: Ship, axes: dict, V_ref: float) -> dict:
    """The operating point of every (eps*, beta, gamma) of the grid, as ``{name: (dims, values, attrs)}``.

    Args:
        ship: the ship; axes: from :func:`grid_axes`; V_ref: reference speed [m/s].

    Returns:
        u, v [m/s], r [rad/s], n [1/s] and the paper's eps* (4.3), beta (2.1), gamma (2.2) [deg]
        (``eps_star_paper``, ``beta_paper``, ``gamma_paper``) on dims (eps_star, beta, gamma).
    """
    e, b, g = np.meshgrid(*(np.deg2rad(axes[k]) for k in ("eps_star", "beta", "gamma")), indexing="ij")
    u, v, r, n, es, be, ga = (np.asarray(x) for x in _grid_kinematics(ship, e, b, g, V_ref))
    dims = ("eps_star", "beta", "gamma")
    return {
        "u": (dims, u, {"units": "m/s", "long_name": "surge velocity"}),
        "v": (dims, v, {"units": "m/s", "long_name": "sway velocity (positive to starboard)"}),
        "r": (dims, r, {"units": "rad/s", "long_name": "yaw rate (positive bow to starboard)"}),
        "n": (dims, n, {"units": "1/s", "long_name": "propeller rate"}),
        "eps_star_paper": (dims, es, {"units": "degree", "long_name": "apparent loading angle, eq. (4.3)"}),
        "beta_paper": (dims, be, {"units": "degree", "long_name": "drift angle, eq. (2.1)"}),
        "gamma_paper": (dims, ga, {"units": "degree", "long_name": "yaw angle, eq. (2.2)"}),
    }


def operating_points(ship: Ship, eps_star_rad, V_ref=None):
    """(u [m/s], n [1/s]) on the constant-V_ref circle for apparent loading angles eps* [rad] (4.3), beta = gamma = 0.

    Args:
        ship: the ship; eps_star_rad: loading angles [rad];
        V_ref: reference speed [m/s] (default :func:`reference_speed`).
    """
    u, _, _, n = grid_points(ship, eps_star_rad, 0.0, 0.0, reference_speed(ship) if V_ref is None else V_ref)
    return u, n


def nondimensional(ds):
    """The map with the force coefficients C_X, C_Y, C_Q of :data:`NONDIMENSIONAL` added.

    C_X = F_X / (1/2 rho A_R V_ref^2), C_Y likewise, C_Q = F_Q / (1/2 rho A_R c V_ref^2), with the
    particulars and V_ref recorded in the map's attributes (``ship_rho_kg_m3``, ``ship_A_R_m2``,
    ``ship_chord_m``, ``V_ref_m_s``), so that a map read back from its file can be scaled too.

    Args:
        ds: a force map (from :func:`rudderjax.forcemap.force_map`) holding the forces to scale.
    """
    a = ds.attrs
    q = 0.5 * float(a["ship_rho_kg_m3"]) * float(a["ship_A_R_m2"]) * float(a["V_ref_m_s"]) ** 2
    if not q > 0:
        raise ValueError(f"cannot scale the map: 1/2 rho A_R V_ref^2 = {q:g} (V_ref = {a['V_ref_m_s']} m/s)")
    out = ds.copy()
    for name, (force, with_chord, long_name) in NONDIMENSIONAL.items():
        if force in ds:
            scale = q * float(a["ship_chord_m"]) if with_chord else q
            out[name] = (ds[force] / scale).assign_attrs(units="1", long_name=long_name)
    return out
