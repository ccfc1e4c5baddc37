"""Truth generators for calibration benchmarks that are not the project's own.

The project's generator is :func:`rudderjax.generate_campaign` with the ship's default tables, the
tables the calibration was developed on. The generators here give a ship and a truth
(:class:`rudderjax.CoefficientsByUKC`) whose shapes nobody tuned the fit to, drawn from a seed:

* ``"random-tables"``: the KCS ship with random smooth periodic tables (:func:`random_truth`): every
  table a low-order Fourier series about a random level within a plausible range, sampled on a 5 deg
  grid (finer than the fit's 15 deg knots, so the fit also meets an interpolation error), a random
  vortex-ring uplift bump in quadrant 4, random torque tables, eta, delta0, jet swirl, and
  longitudinal K_m and eta apart from the lateral ones.
* ``"other-propeller"``: the same kind of random tables on a copy of the KCS with another propeller,
  the Wageningen B4-70 at P/D = 0.8 or the B3-65 at P/D = 1.0 (by seed; the KCS has a B5-75 proxy of
  the KP505).
* ``"other-open-water"``: random tables on a copy of the KCS with another open-water table: the
  package's NACA 0018 section data (``rudderjax/data/sheldahl-klimas/``) taken through the derivation
  of ``scripts/derive_open_water.py`` (lifting line and Viterna-Corrigan) at another aspect ratio,
  1.2-3.0 by seed, instead of the KCS rudder's 1.8. Nothing outside the repository is read.

The fit is given the generator's ship: the propeller and the open-water table are what a user knows;
the coefficients are what the fit has to find.

:func:`campaign` makes the campaign with :func:`rudderjax.generate_campaign` (noise-free) and adds
Gaussian noise of a fixed size in newtons per component: ``noise`` x the rms of that component over
the same programme generated with the KCS's own default coefficients at the same ukc. So every
generator's campaign has the same measurement noise in newtons as the project's 2 % campaign; the
noise relative to its own rms is reported (:func:`campaign` returns it).
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import equinox as eqx
import numpy as np

import rudderjax as rj
from rudderjax.coefficients import Coefficients, CoefficientsByUKC, InflowCoefficients, TorqueCoefficients
from rudderjax.openwater import OpenWater
from rudderjax.propeller import load_thrust_curve

__all__ = ["GENERATORS", "make", "random_truth", "other_open_water", "campaign"]

GENERATORS = ("random-tables", "other-propeller", "other-open-water")
ROOT = Path(__file__).resolve().parents[1]
_GRID = np.arange(-180.0, 180.0, 5.0)  # the truth's knots [deg]
_PROPELLERS = ("wageningen:B4-70:0.8", "wageningen:B3-65:1.0")


def _fourier(rng, order=3):
    """A random periodic shape on the grid, max |value| = 1: sum_k (a_k cos kx + b_k sin kx) / k."""
    x = np.deg2rad(_GRID)
    a, b = rng.standard_normal(order), rng.standard_normal(order)
    f = sum((a[k] * np.cos((k + 1) * x) + b[k] * np.sin((k + 1) * x)) / (k + 1) for k in range(order))
    return f / max(float(np.abs(f).max()), 1e-12)


def _smooth(rng, lo, hi, *, level=None, spread=1.0):
    """A table within [lo, hi]: a random level, plus a Fourier shape of a random amplitude that fits the range."""
    level = rng.uniform(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo)) if level is None else level
    room = min(level - lo, hi - level)
    values = level + spread * rng.uniform(0.3, 1.0) * room * _fourier(rng)
    return rj.Table.from_degrees(_GRID, values)


def _centred(rng, amplitude):
    """A table of mean 0 and max |value| = amplitude (torque terms)."""
    f = _fourier(rng)
    f = f - f.mean()
    return rj.Table.from_degrees(_GRID, amplitude * f / max(float(np.abs(f).max()), 1e-12))


def _uplift(rng):
    """1 + a raised-cosine bump of height 0.2-0.6 inside quadrant 4 (-90 deg < eps* < 0), 1 elsewhere."""
    peak = rng.uniform(-60.0, -15.0)
    half = rng.uniform(10.0, min(30.0, -peak, 90.0 + peak))
    t = np.clip((_GRID - peak) / half, -1.0, 1.0)
    return rj.Table.from_degrees(_GRID, 1.0 + rng.uniform(0.2, 0.6) * 0.5 * (1.0 + np.cos(np.pi * t)))


def _random_set(ship, rng) -> Coefficients:
    eta_null = float(ship.propeller.D_P / ship.rudder.height)
    K_m = _smooth(rng, 0.4, 0.9)
    eta = min(eta_null * rng.uniform(0.8, 1.0), 0.98)
    delta0 = np.deg2rad(rng.uniform(-1.5, 1.5))
    zeta, k_Hv, k_Hr, uplift = _smooth(rng, 0.7, 1.2), _smooth(rng, 0.2, 0.8), _smooth(rng, 0.2, 0.8), _uplift(rng)
    lateral = InflowCoefficients(
        K_m=K_m, zeta=zeta, eta=np.asarray(eta), delta0=np.asarray(delta0), k_Hv=k_Hv, k_Hr=k_Hr, uplift=uplift
    )
    # the longitudinal set: K_m's level and eta apart from the lateral ones (the paper's Table 2), the rest shared
    K_m_x = rj.Table.from_degrees(_GRID, np.clip(np.asarray(K_m.values) * rng.uniform(0.92, 1.08), 0.4, 0.9))
    longitudinal = eqx.tree_at(lambda s: (s.K_m, s.eta), lateral, (K_m_x, np.asarray(min(eta * rng.uniform(0.92, 1.05), 0.98))))
    zero = rj.Table.constant(0.0)
    torque = TorqueCoefficients(
        c_P_eps=_smooth(rng, -0.1, 0.2),
        c_P_alpha=zero,
        F_Q_beta=_centred(rng, rng.uniform(0.005, 0.02)),
        F_Q_gamma=_centred(rng, rng.uniform(0.005, 0.02)),
        F_Q_eps=zero,
    )
    return Coefficients(
        w_T=_smooth(rng, 0.05, 0.45),
        longitudinal=longitudinal,
        lateral=lateral,
        torque=torque,
        swirl=np.asarray(rng.uniform(0.0, 0.12)),
    )


def random_truth(ship, seed: int, *, ukc=(1.0,), stream: int = 0) -> CoefficientsByUKC:
    """Random smooth tables (module docstring), one independent set per ukc, from ``seed``.

    Ranges: K_m 0.4-0.9, zeta 0.7-1.2, k_Hv and k_Hr 0.2-0.8, w_T 0.05-0.45 (each a level in the
    middle half of its range plus a Fourier shape of order 3 that stays inside it), uplift 1 + a bump
    of 0.2-0.6, c_P(eps*) -0.1..0.2 chords, F_Q(beta) and F_Q(gamma) of mean 0 and amplitude
    0.005-0.02, eta 0.8-1.0 x D_P/b, delta0 within +-1.5 deg, swirl 0-0.12; c_P(alpha) and F_Q(eps*)
    0 (torque model 5.3 does not read them). ``stream``: another sequence of draws for the same seed
    (each generator of :func:`make` has its own, so that no two generators share a truth).
    """
    rng = np.random.default_rng([int(seed), 7919, int(stream)])
    return CoefficientsByUKC(ukc=tuple(float(u) for u in ukc), sets=tuple(_random_set(ship, rng) for _ in ukc))


def _derive_module():
    spec = importlib.util.spec_from_file_location("derive_open_water", ROOT / "scripts" / "derive_open_water.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def other_open_water(aspect_ratio: float) -> OpenWater:
    """The all-movable NACA 0018 rudder of ``scripts/derive_open_water.py`` at another aspect ratio
    (steps 1-5 of that script, from the package's section data), mirrored to -180..180 deg."""
    mod = _derive_module()
    mod.AR = float(aspect_ratio)  # the derivation reads the aspect ratio from its module
    grid, CL, CD, CP = mod.derive()
    a = np.concatenate([-grid[::-1], grid[1:-1]])
    name = f"naca0018_ar{aspect_ratio:.2f}"
    table = lambda v: rj.Table.from_degrees(a, v)  # noqa: E731
    return OpenWater(
        C_L=table(np.concatenate([-CL[::-1], CL[1:-1]])),
        C_D=table(np.concatenate([CD[::-1], CD[1:-1]])),
        c_P=table(np.concatenate([CP[::-1], CP[1:-1]])),
        name=name,
    )


def make(generator: str, seed: int, *, ukc=(1.0,)):
    """(ship, truth, description) of a generator (:data:`GENERATORS`) and seed."""
    ship = rj.load_ship("kcs")
    rng = np.random.default_rng([int(seed), 104729])
    if generator == "random-tables":
        info = "KCS, random smooth tables"
    elif generator == "other-propeller":
        spec = _PROPELLERS[int(seed) % len(_PROPELLERS)]
        ship = eqx.tree_at(lambda s: s.propeller.C_T, ship, load_thrust_curve(spec))
        info = f"KCS with {spec.split(':', 1)[1]}, random smooth tables"
    elif generator == "other-open-water":
        ar = float(np.round(rng.uniform(1.2, 3.0), 2))
        ship = eqx.tree_at(lambda s: s.rudder.open_water, ship, other_open_water(ar))
        info = f"KCS with a NACA 0018 rudder of aspect ratio {ar:.2f}, random smooth tables"
    else:
        raise ValueError(f"unknown generator {generator!r}; choose from {list(GENERATORS)}")
    return ship, random_truth(ship, seed, ukc=ukc, stream=GENERATORS.index(generator)), info


def campaign(ship, truth, *, ukc=(1.0,), size="paper", seed=0, noise=0.02):
    """The campaign of a truth with noise fixed in newtons (module docstring).

    Returns:
        (campaign, noise_info): the campaign, and per ukc and component the noise [N, N m] and the
        noise relative to that component's rms in this campaign.
    """
    clean = rj.generate_campaign(ship, truth, ukc=ukc, size=size, noise=0.0, seed=seed)
    reference = rj.generate_campaign(rj.load_ship("kcs"), None, ukc=ukc, size=size, noise=0.0, seed=seed)
    rng = np.random.default_rng([int(seed), 15485863])
    out, info = {}, {}
    for k in ("F_X", "F_Y", "F_Q", "T_P"):
        x = np.array(getattr(clean, k), float)
        for u in ukc:
            m = np.isclose(clean.ukc, u)
            sigma = noise * float(np.sqrt(np.mean(getattr(reference, k)[m] ** 2)))
            info.setdefault(float(u), {})[k] = {"newtons": sigma, "relative": sigma / float(np.sqrt(np.mean(x[m] ** 2)))}
            x[m] = x[m] + sigma * rng.standard_normal(int(m.sum()))
        out[k] = x
    return dataclasses.replace(clean, **out, source="synthetic (benchmarks/generators.py)"), info
