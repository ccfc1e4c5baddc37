"""Baselines for the benchmarks: the same equations as rudderjax, written the way existing codes do.

* :func:`numpy_force_map`: a straightforward vectorised NumPy transcription (np.interp table lookups,
  arctan2 then sin/cos, quadrant branches with np.where), float64.
* :func:`scalar_forces`: a scalar Python loop body, one operating point at a time, as MMG simulation
  codes evaluate the forces inside their ODE right-hand side. Two libraries for the same body:
  ``MATH`` (``math`` and ``bisect``: the fastest plain Python) and ``NUMPY`` (NumPy functions on
  Python floats and ``np.interp`` per table, which is how the open MMG code shipmmg
  (github.com/ShipMMG/shipmmg, ``mmg_3dof.py``) writes its per-step force evaluation).

Both read the same ship and coefficient tables as rudderjax, and the benchmark checks that they give
the same numbers before it times them.
"""

import bisect
import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np


def _table(t):
    k = np.asarray(t.knots, float)
    v = np.asarray(t.values, float)
    return np.concatenate([k, [k[0] + 2 * np.pi]]), np.concatenate([v, v[:1]])


def _interp(x, tab):
    k, v = tab
    return np.interp(k[0] + np.mod(x - k[0], 2 * np.pi), k, v)


def prepare(ship, c):
    """Plain-number copies of everything the equations need."""
    ow = ship.rudder.open_water
    tabs = {
        "w_T": _table(c.w_T),
        "C_T": _table(ship.propeller.C_T.jet),
        "C_L": _table(ow.C_L),
        "C_D": _table(ow.C_D),
        "c_P": _table(ow.c_P),
        "c_P_eps": _table(c.torque.c_P_eps),
        "F_Q_beta": _table(c.torque.F_Q_beta),
        "F_Q_gamma": _table(c.torque.F_Q_gamma),
    }
    for d in ("longitudinal", "lateral"):
        s = getattr(c, d)
        for name in ("K_m", "zeta", "k_Hv", "k_Hr", "uplift"):
            tabs[f"{d}.{name}"] = _table(getattr(s, name))
        tabs[f"{d}.eta"] = float(s.eta)
        tabs[f"{d}.delta0"] = float(s.delta0)
    scal = dict(
        rho=float(ship.rho),
        L=float(ship.L_pp),
        D=float(ship.propeller.D_P),
        A=float(ship.rudder.A_R),
        c=float(ship.rudder.chord),
    )
    return tabs, scal


def numpy_force_map(tabs, scal, u, v, r, n, delta):
    """F_X, F_Y, F_Q (torque model 5.3) for arrays of operating points; delta in rad."""
    D, L = scal["D"], scal["L"]
    beta = np.arctan2(-v, u)
    gamma = np.arctan2(0.5 * r * L, u)
    eps_star = np.arctan2(u, 0.7 * np.pi * n * D)
    w_T = _interp(eps_star, tabs["w_T"])
    u_P = (1 - w_T) * u
    n_D = 0.7 * np.pi * n * D
    eps = np.arctan2(u_P, n_D)
    C_T = _interp(eps, tabs["C_T"])
    V_P = np.sqrt(u_P**2 + n_D**2)
    s = np.sin(eps)
    q1 = (u >= 0) & (n >= 0)
    q2 = (u >= 0) & (n < 0)
    q3 = (u < 0) & (n <= 0)
    q4 = (u < 0) & (n > 0)
    out = {}
    for d in ("longitudinal", "lateral"):
        K = _interp(delta, tabs[f"{d}.K_m"])
        zeta = _interp(eps_star, tabs[f"{d}.zeta"])
        upl = _interp(eps_star, tabs[f"{d}.uplift"])
        eta = tabs[f"{d}.eta"]
        R1 = np.sqrt(np.maximum(s**2 + C_T, 0.0))
        R = np.sqrt(s**2 + np.abs(C_T))
        # quadrant by quadrant, as printed
        u_R1 = zeta * np.sqrt(eta * ((1 - K / zeta) * s + K / zeta * R1) ** 2 + (1 - eta) * s**2) * V_P
        rp2 = (zeta + 1 - K) * s - (1 - K) * R
        inner2 = (1 + (1 - K) / zeta) * s - (1 - K) / zeta * R
        dom2 = np.abs(rp2) >= zeta * np.sqrt((1 - eta) / eta) * np.abs(s)
        sg2 = np.sign(rp2)
        u_R2 = (
            np.where(
                dom2,
                zeta * sg2 * np.sqrt(np.abs(eta * inner2**2 + sg2 * (1 - eta) * s**2)),
                zeta * np.sqrt(np.abs(sg2 * eta * inner2**2 + (1 - eta) * s**2)),
            )
            * V_P
        )
        u_R3 = -zeta * np.sqrt(eta * (-s + (1 - K) / zeta * (R + s)) ** 2 + (1 - eta) * s**2) * V_P
        K4 = K * upl
        rp4 = (zeta + K4) * s + K4 * R
        inner4 = (1 + K4 / zeta) * s + K4 / zeta * R
        dom4 = np.abs(rp4) >= zeta * np.sqrt((1 - eta) / eta) * np.abs(s)
        sg4 = np.sign(rp4)
        u_R4 = (
            np.where(
                dom4,
                zeta * sg4 * np.sqrt(np.abs(eta * inner4**2 - sg4 * (1 - eta) * s**2)),
                -zeta * np.sqrt(np.abs(sg4 * eta * inner4**2 - (1 - eta) * s**2)),
            )
            * V_P
        )
        u_R = np.select([q1, q2, q3, q4], [u_R1, u_R2, u_R3, u_R4])
        v_R = _interp(beta, tabs[f"{d}.k_Hv"]) * v - _interp(gamma, tabs[f"{d}.k_Hr"]) * r * 0.5 * L
        beta_R = np.arctan2(-v_R, u_R)
        V_R2 = u_R**2 + v_R**2
        alpha = delta + tabs[f"{d}.delta0"] + beta_R
        C_L = _interp(alpha, tabs["C_L"])
        C_D = _interp(alpha, tabs["C_D"])
        q = 0.5 * scal["rho"] * scal["A"] * V_R2
        out[d] = (
            q * (C_L * np.sin(beta_R) - C_D * np.cos(beta_R)),
            q * (C_L * np.cos(beta_R) + C_D * np.sin(beta_R)),
            alpha,
        )
    F_X = out["longitudinal"][0]
    F_Y, alpha = out["lateral"][1], out["lateral"][2]
    qs = 0.5 * scal["rho"] * scal["A"] * scal["c"]
    F_Q = (
        F_Y * (_interp(alpha, tabs["c_P"]) + _interp(eps_star, tabs["c_P_eps"])) * scal["c"]
        + qs * (u**2 + v**2) * _interp(beta, tabs["F_Q_beta"])
        + qs * (u**2 + (0.5 * r * L) ** 2) * _interp(gamma, tabs["F_Q_gamma"])
    )
    return F_X, F_Y, F_Q


def _s_interp(x, tab):
    k, v = tab
    xw = k[0] + math.fmod(x - k[0], 2 * math.pi)
    if xw < k[0]:
        xw += 2 * math.pi
    i = min(max(bisect.bisect_right(k, xw) - 1, 0), len(k) - 2)
    t = (xw - k[i]) / (k[i + 1] - k[i])
    return v[i] + t * (v[i + 1] - v[i])


def _np_interp(x, tab):
    return float(_interp(x, tab))


class _Lib(NamedTuple):
    """The scalar functions a loop body calls."""

    atan2: Callable
    sqrt: Callable
    hypot: Callable
    sin: Callable
    cos: Callable
    copysign: Callable
    interp: Callable


MATH = _Lib(math.atan2, math.sqrt, math.hypot, math.sin, math.cos, math.copysign, _s_interp)
NUMPY = _Lib(np.arctan2, np.sqrt, np.hypot, np.sin, np.cos, np.copysign, _np_interp)


def as_lists(tabs):
    """The tables as Python lists, for the scalar loop (done once, as a simulator loads its tables)."""
    return {k: (list(map(float, t[0])), list(map(float, t[1]))) if isinstance(t, tuple) else t for k, t in tabs.items()}


def scalar_forces(tl, scal, u, v, r, n, delta, lib=MATH):
    """One operating point at a time (the MMG-code way) with the functions of ``lib``. Returns (F_X, F_Y, F_Q)."""
    atan2, sqrt, interp = lib.atan2, lib.sqrt, lib.interp
    D, L = scal["D"], scal["L"]
    beta = atan2(-v, u)
    gamma = atan2(0.5 * r * L, u)
    eps_star = atan2(u, 0.7 * math.pi * n * D)
    w_T = interp(eps_star, tl["w_T"])
    u_P = (1 - w_T) * u
    n_D = 0.7 * math.pi * n * D
    eps = atan2(u_P, n_D)
    C_T = interp(eps, tl["C_T"])
    V_P = lib.hypot(u_P, n_D)
    s = lib.sin(eps)
    res = {}
    for d in ("longitudinal", "lateral"):
        K = interp(delta, tl[f"{d}.K_m"])
        zeta = interp(eps_star, tl[f"{d}.zeta"])
        eta = tl[f"{d}.eta"]
        if u >= 0 and n >= 0:
            inner = (1 - K / zeta) * s + K / zeta * sqrt(max(s * s + C_T, 0.0))
            u_R = zeta * sqrt(eta * inner**2 + (1 - eta) * s * s) * V_P
        elif u >= 0:
            R = sqrt(s * s + abs(C_T))
            rp = (zeta + 1 - K) * s - (1 - K) * R
            inner = (1 + (1 - K) / zeta) * s - (1 - K) / zeta * R
            sg = lib.copysign(1.0, rp) if rp != 0 else 0.0
            if abs(rp) >= zeta * sqrt((1 - eta) / eta) * abs(s):
                u_R = zeta * sg * sqrt(abs(eta * inner**2 + sg * (1 - eta) * s * s)) * V_P
            else:
                u_R = zeta * sqrt(abs(sg * eta * inner**2 + (1 - eta) * s * s)) * V_P
        elif n <= 0:
            R = sqrt(s * s + abs(C_T))
            u_R = -zeta * sqrt(eta * (-s + (1 - K) / zeta * (R + s)) ** 2 + (1 - eta) * s * s) * V_P
        else:
            R = sqrt(s * s + abs(C_T))
            K4 = K * interp(eps_star, tl[f"{d}.uplift"])
            rp = (zeta + K4) * s + K4 * R
            inner = (1 + K4 / zeta) * s + K4 / zeta * R
            sg = lib.copysign(1.0, rp) if rp != 0 else 0.0
            if abs(rp) >= zeta * sqrt((1 - eta) / eta) * abs(s):
                u_R = zeta * sg * sqrt(abs(eta * inner**2 - sg * (1 - eta) * s * s)) * V_P
            else:
                u_R = -zeta * sqrt(abs(sg * eta * inner**2 - (1 - eta) * s * s)) * V_P
        v_R = interp(beta, tl[f"{d}.k_Hv"]) * v - interp(gamma, tl[f"{d}.k_Hr"]) * r * 0.5 * L
        beta_R = atan2(-v_R, u_R)
        alpha = delta + tl[f"{d}.delta0"] + beta_R
        C_L, C_D = interp(alpha, tl["C_L"]), interp(alpha, tl["C_D"])
        q = 0.5 * scal["rho"] * scal["A"] * (u_R * u_R + v_R * v_R)
        res[d] = (
            q * (C_L * lib.sin(beta_R) - C_D * lib.cos(beta_R)),
            q * (C_L * lib.cos(beta_R) + C_D * lib.sin(beta_R)),
            alpha,
        )
    F_Y, alpha = res["lateral"][1], res["lateral"][2]
    qs = 0.5 * scal["rho"] * scal["A"] * scal["c"]
    F_Q = (
        F_Y * (interp(alpha, tl["c_P"]) + interp(eps_star, tl["c_P_eps"])) * scal["c"]
        + qs * (u * u + v * v) * interp(beta, tl["F_Q_beta"])
        + qs * (u * u + (0.5 * r * L) ** 2) * interp(gamma, tl["F_Q_gamma"])
    )
    return res["longitudinal"][0], F_Y, F_Q
