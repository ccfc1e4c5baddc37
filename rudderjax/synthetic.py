"""Synthetic captive-test campaigns like the paper's (sec. 3), generated from a known coefficient set.

Per under-keel clearance the generator lays out the test families of a harbour-manoeuvring captive
programme, with ahead and astern propulsion over the full drift and yaw range:

* ``bollard``: u = v = r = 0, propeller ahead and astern, harmonic rudder delta = 35 sin(2 pi t / T);
* ``straight``: straight-line tests over speeds and propeller rates in all four quadrants, rudder steps;
* ``drift``: static drift over beta in [-180, 180) deg at two speeds, three propeller rates, three rudder angles;
* ``yaw``: harmonic yaw r = r_a sin(2 pi t / T) with a yaw-angle amplitude of 20 deg;
* ``drift_yaw``: harmonic yaw at a fixed drift angle;
* ``rudder_sweep``: slow rudder sweeps -35..35 deg ahead and astern.

Speeds and rates are multiples of the ship's reference point (u_ref, n_ref). Forces come from the
model with the *truth* coefficients; then seeded Gaussian measurement noise of standard deviation
``noise`` x (the rms of that component over the clean campaign) is added to F_X, F_Y, F_Q and T_P,
optionally the quadrant-4 lateral-force oscillations of Fig. 11 (amplitude ``q4_oscillation`` x the
jet-force scale 1/2 rho A_R (0.7 pi n D_P)^2 at each sample, random phase), and T_P from the propeller
model (4.1) with the truth w_T(eps*). Any coefficient can be set to its null value (``null=``), and
any effect of the library (:data:`rudderjax.effects.EFFECTS`) added to the truth at an amplitude
(``effects=``, its nominal shape or a random one of the same size with ``effect_seed``): this is how a
study hides or removes an effect. A truth whose torque tables the chosen torque model does not read is
an error (the campaign would not contain what the truth says).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .campaign import Campaign
from .coefficients import CoefficientsByUKC, InflowCoefficients, TorqueCoefficients
from .kinematics import apparent_loading_angle
from .model import evaluate, select_coefficients
from .propeller import thrust
from .ship import Ship
from .tables import Table
from .torque import TORQUE_MODELS, TORQUE_TABLES

__all__ = ["NULLABLE", "with_null", "with_effects", "check_torque_truth", "captive_programme", "generate_campaign"]


def _null_of(ship, name, current):
    """The null value of a coefficient (docs/model.md: every table has one)."""
    field = name.split(".")[-1]
    if isinstance(current, Table):
        values = np.asarray(current.values)
        if field == "uplift":
            return Table.constant(1.0)
        if field in ("c_P_eps", "c_P_alpha", "F_Q_beta", "F_Q_gamma", "F_Q_eps"):
            return Table.constant(0.0)
        return Table.constant(float(np.mean(values)))  # K_m, zeta, w_T, k_Hv, k_Hr: a constant
    if field == "eta":
        return np.asarray(float(ship.propeller.D_P / ship.rudder.height))
    if field == "delta0":
        return np.asarray(0.0)
    raise ValueError(f"no null value for {name!r}")


NULLABLE = (
    "w_T",
    *(f"{d}.{f.name}" for d in ("longitudinal", "lateral") for f in dataclasses.fields(InflowCoefficients)),
    *(f"torque.{f.name}" for f in dataclasses.fields(TorqueCoefficients)),
)


def with_null(ship: Ship, coefficients, names) -> object:
    """``coefficients`` with each named coefficient (e.g. "lateral.uplift", "torque.c_P_eps") at its null value."""
    if isinstance(coefficients, CoefficientsByUKC):
        return CoefficientsByUKC(ukc=coefficients.ukc, sets=tuple(with_null(ship, c, names) for c in coefficients.sets))
    c = coefficients
    for name in names:
        if name not in NULLABLE:
            raise ValueError(f"unknown coefficient {name!r}; choose from {list(NULLABLE)}")
        parts = name.split(".")

        def get(x, parts=parts):
            for p in parts:
                x = getattr(x, p)
            return x

        c = eqx.tree_at(get, c, _null_of(ship, name, get(c)))
    return c


def captive_programme(ship: Ship, size: str = "paper", tests=None):
    """The test programme per ukc: a list of dicts (test_type, arrays u, v, r, n, delta_deg, t).

    ``size`` names a programme of :func:`rudderjax.programme.programme`: "paper" has more than 400 tests
    per ukc (as sec. 3), "small" 30 (for tests), "dense" about 2,000; ``tests`` (a list of
    :class:`rudderjax.programme.CaptiveTest`, e.g. a test plan) replaces the named programme.
    """
    from .programme import programme, run_samples

    tests = programme(size) if tests is None else list(tests)
    ref = dict(u_ref=float(ship.u_ref), n_ref=float(ship.n_ref), L_pp=float(ship.L_pp))
    return [dict(test_type=t.test_type, **run_samples(t, **ref)) for t in tests]


def _check_arguments(*, ukc, noise, seed, q4_oscillation, null):
    for name, value in (("noise", noise), ("q4_oscillation", q4_oscillation)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
    levels = np.atleast_1d(np.asarray(ukc, dtype=float))
    if levels.size == 0 or not np.all(np.isfinite(levels) & (levels > 0)):
        raise ValueError(f"ukc must be one or more finite numbers > 0, got {ukc!r}")
    unknown = [name for name in null if name not in NULLABLE]
    if unknown:
        raise ValueError(f"unknown coefficient(s) {unknown} in null; choose from {list(NULLABLE)}")


def _effect_amplitudes(effects) -> list:
    """``effects`` (names, a mapping name -> amplitude, or (name, amplitude) pairs) as checked pairs."""
    from .effects import EFFECTS

    pairs = (
        list(effects.items()) if isinstance(effects, dict) else [(e, 1.0) if isinstance(e, str) else tuple(e) for e in effects]
    )
    for name, amplitude in pairs:
        if name not in EFFECTS:
            raise ValueError(f"unknown effect {name!r}; the library has {list(EFFECTS)}")
        if (
            isinstance(amplitude, bool)
            or not isinstance(amplitude, (int, float, np.floating, np.integer))
            or not np.isfinite(amplitude)
        ):
            raise ValueError(f"effect {name}: the amplitude must be a finite number, got {amplitude!r}")
    return [(str(n), float(a)) for n, a in pairs]


def with_effects(coefficients, effects, *, seed: int | None = None):
    """``coefficients`` (a set or a :class:`CoefficientsByUKC`) with each effect of ``effects`` added
    (:func:`rudderjax.effects.with_effect`, in order; with ``seed``, the k-th effect gets the random shape
    of seed + k, the same at every ukc)."""
    from .effects import with_effect

    pairs = _effect_amplitudes(effects)
    if isinstance(coefficients, CoefficientsByUKC):
        return CoefficientsByUKC(ukc=coefficients.ukc, sets=tuple(with_effects(c, pairs, seed=seed) for c in coefficients.sets))
    c = coefficients
    for k, (name, amplitude) in enumerate(pairs):
        c = with_effect(c, name, amplitude, seed=None if seed is None else int(seed) + k)
    return c


def check_torque_truth(coefficients, torque_model: str) -> None:
    """Raise ValueError when a torque table that ``torque_model`` does not read is not zero in the truth
    (its null value): the campaign's F_Q would not contain it."""
    if torque_model not in TORQUE_MODELS:
        raise ValueError(f"torque_model must be one of {list(TORQUE_MODELS)}, got {torque_model!r}")
    sets = coefficients.sets if isinstance(coefficients, CoefficientsByUKC) else (coefficients,)
    ignored = [f.name for f in dataclasses.fields(TorqueCoefficients) if f.name not in TORQUE_TABLES[torque_model]]
    for name in ignored:
        if any(np.any(np.asarray(getattr(c.torque, name).values) != 0) for c in sets):
            readers = [m for m in TORQUE_MODELS if name in TORQUE_TABLES[m]]
            raise ValueError(
                f"the truth's torque.{name} is not zero, but torque model {torque_model} does not read it: choose a "
                f"torque model that does ({', '.join(readers)}) or set it to its null value (null=['torque.{name}'] in "
                f"Python, --null torque.{name} on the command line)"
            )


def _noise_free(ship, truth, matrix, ukc, null, torque_model) -> dict:
    """The campaign's columns without noise: every test of ``matrix`` at every ukc, the model's forces and
    the thrust (4.1) at the truth's w_T(eps*)."""
    cols = {
        k: [] for k in ("test_id", "test_type", "sample", "t", "ukc", "u", "v", "r", "n", "delta", "F_X", "F_Y", "F_Q", "T_P")
    }
    keys = ("u", "v", "r", "n", "delta")
    flat = {k: np.concatenate([t[k] for t in matrix]) for k in keys}  # one model call per ukc, one compilation
    for uk in ukc:
        c = with_null(ship, select_coefficients(truth, uk if isinstance(truth, CoefficientsByUKC) else None), null)
        u, v, r, n, d = (jnp.asarray(flat[k]) for k in keys)
        f = evaluate(ship, c, u, v, r, n, jnp.deg2rad(d), torque_model=torque_model)
        w_T = c.w_T(apparent_loading_angle(u, n, D_P=ship.propeller.D_P))
        T_P = thrust(ship.propeller.C_T, u, n, rho=ship.rho, D_P=ship.propeller.D_P, w_T=w_T)
        for j, test in enumerate(matrix):
            m = test["t"].size
            cols["test_id"] += [f"ukc{100 * uk:03.0f}-{test['test_type']}-{j:04d}"] * m
            cols["test_type"] += [test["test_type"]] * m
            cols["sample"].append(np.arange(m))
            cols["t"].append(test["t"])
            cols["ukc"].append(np.full(m, float(uk)))
        for k in keys:
            cols[k].append(flat[k])
        for k, x in (("F_X", f.F_X), ("F_Y", f.F_Y), ("F_Q", f.F_Q), ("T_P", T_P)):
            cols[k].append(np.asarray(x, float))
    return {k: np.concatenate(v) if k not in ("test_id", "test_type") else np.asarray(v, dtype=str) for k, v in cols.items()}


def generate_campaign(
    ship: Ship,
    truth=None,
    *,
    ukc=(1.0, 0.5, 0.2, 0.1),
    size: str = "paper",
    noise: float = 0.02,
    seed: int = 0,
    q4_oscillation: float = 0.0,
    null=(),
    effects=(),
    effect_seed: int | None = None,
    torque_model: str = "5.3",
    tests=None,
    noise_newtons=None,
) -> Campaign:
    """A synthetic campaign from known coefficients (default: the ship's), with seeded noise.

    Args:
        ship: the ship; truth: a coefficient set or per-ukc collection (default ``ship.coefficients``).
        ukc: under-keel clearances to generate; size: "paper" (> 400 tests per ukc), "small" or "dense"
            (:func:`rudderjax.programme.programme`).
        noise: standard deviation of the measurement noise as a fraction of each component's rms.
        seed: random seed (numpy Generator).
        q4_oscillation: amplitude of the Fig. 11 quadrant-4 lateral-force oscillations, as a fraction
            of the jet-force scale 1/2 rho A_R (0.7 pi n D_P)^2 (0 = none).
        null: coefficient names set to their null value in the truth (see :data:`NULLABLE`).
        effects: effects of :data:`rudderjax.effects.EFFECTS` added to the truth after ``null``: names
            (amplitude 1, the nominal example), a mapping name -> amplitude, or (name, amplitude) pairs.
        effect_seed: None (the nominal shapes) or a seed of random shapes of the same size (:func:`with_effects`).
        torque_model: "2.9", "5.3", "5.12" or "combined"; the truth's torque tables that it does not read
            must be zero (:func:`check_torque_truth`).
        tests: the tests to run (a list of :class:`rudderjax.programme.CaptiveTest`, e.g. a test plan's);
            None: the programme ``size``.
        noise_newtons: the noise's standard deviation of F_X, F_Y [N], F_Q [N m] and T_P [N] (four
            numbers) instead of ``noise`` x each component's rms: the same noise for every programme,
            as a comparison of designs needs (the rms depends on the tests chosen).

    Raises:
        ValueError: a noise or oscillation amplitude that is negative or not finite (NaN noise would
            write a campaign whose forces are all "not measured"), a seed that is not a whole number
            >= 0, an empty ukc list or a ukc that is not > 0, an unknown ``null`` name, effect or
            ``size``, a torque table the torque model does not read.
    """
    _check_arguments(ukc=ukc, noise=noise, seed=seed, q4_oscillation=q4_oscillation, null=null)
    truth = ship.coefficients if truth is None else truth
    if null:
        truth = with_null(ship, truth, null)
    if effects:
        truth = with_effects(truth, effects, seed=effect_seed)
    check_torque_truth(truth, torque_model)
    null = ()
    rng = np.random.default_rng(seed)
    if noise_newtons is not None:
        noise_newtons = np.asarray(noise_newtons, float)
        if noise_newtons.shape != (4,) or not np.all(np.isfinite(noise_newtons) & (noise_newtons >= 0)):
            raise ValueError(f"noise_newtons must be four finite numbers >= 0 (F_X, F_Y, F_Q, T_P), got {noise_newtons!r}")
    matrix = captive_programme(ship, size, tests)
    if not matrix:
        raise ValueError("no tests to run")
    arrays = _noise_free(ship, truth, matrix, ukc, null, torque_model)
    if q4_oscillation:
        q4 = (arrays["u"] < 0) & (arrays["n"] > 0)
        scale = 0.5 * float(ship.rho) * float(ship.rudder.A_R) * (0.7 * np.pi * arrays["n"] * float(ship.propeller.D_P)) ** 2
        phase = rng.uniform(0, 2 * np.pi, arrays["u"].size)
        arrays["F_Y"] = arrays["F_Y"] + np.where(q4, q4_oscillation * scale * np.sin(phase), 0.0)
    for j, k in enumerate(("F_X", "F_Y", "F_Q", "T_P")):
        sd = noise * float(np.sqrt(np.mean(arrays[k] ** 2))) if noise_newtons is None else float(noise_newtons[j])
        arrays[k] = arrays[k] + sd * rng.standard_normal(arrays[k].size)
    return Campaign(
        **{k: arrays[k] for k in ("test_id", "test_type", "ukc", "u", "v", "r", "n", "delta", "F_X", "F_Y", "F_Q", "T_P")},
        sample=arrays["sample"].astype(float),
        extra={"t": np.asarray([repr(float(x)) for x in arrays["t"]], dtype=str)},
        source="synthetic",
    )
