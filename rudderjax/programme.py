"""Captive-test programmes: the test families of the paper's sec. 3, each a parameterised test.

A *test* is one captive run: a family (``test_type``) and its parameters; :func:`run_samples` makes its
samples (operating points at the sample times) as the campaign generator and the test planner use
them. Speeds and rates are multiples of the ship's reference point (u_ref, n_ref):

================  ==========================================================================================
test_type         parameters (one row of ``plan.csv``; the others empty)
================  ==========================================================================================
``bollard``       n_ratio: u = v = r = 0, harmonic rudder delta = 35 sin(2 pi t / 20 s), 20 samples
``straight``      speed_ratio, n_ratio, samples: u = speed_ratio u_ref, rudder steps over -35..35 deg
``drift``         speed_ratio, n_ratio, delta_deg, samples: static drift, beta over [-180, 180) deg at
                  U = speed_ratio u_ref (u = U cos beta, v = -U sin beta)
``yaw``           speed_ratio, n_ratio, delta_deg: harmonic yaw r = r_a sin(2 pi t / 20 s), 16 samples,
                  yaw-angle amplitude 20 deg (r_a = 2 |u| tan 20 deg / L_pp); speed_ratio < 0 astern
``drift_yaw``     drift_deg, speed_ratio, n_ratio, delta_deg: harmonic yaw (amplitude 15 deg) at a fixed
                  drift angle
``rudder_sweep``  speed_ratio, n_ratio, samples: a slow rudder sweep -35..35 deg
================  ==========================================================================================

Programmes (:func:`programme`): ``"paper"`` (418 tests per ukc, as sec. 3: more than 400),
``"small"`` (30, for tests and quick studies) and ``"dense"`` (about 2,000: finer grids of every family's
parameters, the test planner's larger pool). Every family's parameters are given in the programme's own
units (ratios and degrees), never derived from a ship, so a plan written for one ship can be run on another.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["TEST_TYPES", "PARAMETERS", "CaptiveTest", "programme", "run_samples", "PROGRAMMES"]

TEST_TYPES = ("bollard", "straight", "drift", "yaw", "drift_yaw", "rudder_sweep")
PARAMETERS = ("speed_ratio", "n_ratio", "delta_deg", "drift_deg", "samples")
"""The parameter columns of a test (a plan's columns after ``test_type``)."""
_USES = {
    "bollard": ("n_ratio",),
    "straight": ("speed_ratio", "n_ratio", "samples"),
    "drift": ("speed_ratio", "n_ratio", "delta_deg", "samples"),
    "yaw": ("speed_ratio", "n_ratio", "delta_deg"),
    "drift_yaw": ("drift_deg", "speed_ratio", "n_ratio", "delta_deg"),
    "rudder_sweep": ("speed_ratio", "n_ratio", "samples"),
}
PROGRAMMES = ("paper", "small", "dense")
_PERIOD = 20.0  # [s] of the harmonic tests


@dataclasses.dataclass(frozen=True)
class CaptiveTest:
    """One captive test: its family and parameters (None where the family does not use one)."""

    test_type: str
    speed_ratio: float | None = None
    n_ratio: float | None = None
    delta_deg: float | None = None
    drift_deg: float | None = None
    samples: int | None = None

    def __post_init__(self):
        if self.test_type not in TEST_TYPES:
            raise ValueError(f"unknown test_type {self.test_type!r}; choose from {list(TEST_TYPES)}")
        for name in PARAMETERS:
            value = getattr(self, name)
            needed = name in _USES[self.test_type]
            if needed and value is None:
                raise ValueError(f"a {self.test_type} test needs {name}")
            if not needed and value is not None:
                raise ValueError(f"a {self.test_type} test has no {name} (it uses {list(_USES[self.test_type])})")
            if value is not None and not np.isfinite(value):
                raise ValueError(f"{self.test_type} test: {name} = {value!r} is not a finite number")
        if self.samples is not None and (int(self.samples) != self.samples or self.samples < 2):
            raise ValueError(f"{self.test_type} test: samples = {self.samples!r} must be a whole number >= 2")

    def parameters(self) -> dict:
        """The parameters this test's family uses, by name."""
        return {k: getattr(self, k) for k in _USES[self.test_type]}


def run_samples(test: CaptiveTest, *, u_ref: float, n_ref: float, L_pp: float) -> dict:
    """The samples of ``test``: a dict of arrays t [s], u, v [m/s], r [rad/s], n [1/s], delta [deg]."""
    kind, p = test.test_type, test
    if kind == "bollard":
        t = np.linspace(0.0, _PERIOD, 21)[:-1]
        return _arrays(t, 0.0, 0.0, 0.0, p.n_ratio * n_ref, 35.0 * np.sin(2 * np.pi * t / _PERIOD))
    if kind == "straight":
        steps = np.linspace(-35.0, 35.0, int(p.samples))
        return _arrays(np.arange(steps.size), p.speed_ratio * u_ref, 0.0, 0.0, p.n_ratio * n_ref, steps)
    if kind == "drift":
        betas = np.arange(-180.0, 180.0, 360.0 / int(p.samples))
        U = p.speed_ratio * u_ref
        b = np.deg2rad(betas)
        return _arrays(np.arange(betas.size), U * np.cos(b), -U * np.sin(b), 0.0, p.n_ratio * n_ref, p.delta_deg)
    t16 = np.linspace(0.0, _PERIOD, 17)[:-1]
    if kind == "yaw":
        u = p.speed_ratio * u_ref
        r_a = 2.0 * abs(u) * np.tan(np.deg2rad(20.0)) / L_pp
        return _arrays(t16, u, 0.0, r_a * np.sin(2 * np.pi * t16 / _PERIOD), p.n_ratio * n_ref, p.delta_deg)
    if kind == "drift_yaw":
        U, b = p.speed_ratio * u_ref, np.deg2rad(p.drift_deg)
        r_a = 2.0 * U * np.cos(b) * np.tan(np.deg2rad(15.0)) / L_pp
        r = r_a * np.sin(2 * np.pi * t16 / _PERIOD)
        return _arrays(t16, U * np.cos(b), -U * np.sin(b), r, p.n_ratio * n_ref, p.delta_deg)
    sweep = np.linspace(-35.0, 35.0, int(p.samples))  # rudder_sweep
    return _arrays(np.arange(sweep.size), p.speed_ratio * u_ref, 0.0, 0.0, p.n_ratio * n_ref, sweep)


def _arrays(t, u, v, r, n, delta) -> dict:
    t = np.asarray(t, float)
    b = lambda x: np.broadcast_to(np.asarray(x, float), t.shape).copy()  # noqa: E731
    return dict(t=t, u=b(u), v=b(v), r=b(r), n=b(n), delta=b(delta))


def programme(size: str = "paper") -> list:
    """The tests of a programme per ukc (a list of :class:`CaptiveTest`, in the generator's order)."""
    if size not in PROGRAMMES:
        raise ValueError(f"programme must be one of {list(PROGRAMMES)}, got {size!r}")
    if size == "dense":
        return _dense()
    big = size == "paper"
    tests = [CaptiveTest("bollard", n_ratio=float(k)) for k in (np.linspace(-1.5, 1.5, 16) if big else (-1.0, -0.5, 0.5, 1.0))]
    for ku in np.linspace(-0.8, 1.5, 14) if big else (-0.6, -0.2, 0.4, 1.0):
        for kn in np.linspace(-1.5, 1.5, 11) if big else (-1.0, 0.0, 1.0):
            tests.append(CaptiveTest("straight", speed_ratio=float(ku), n_ratio=float(kn), samples=15 if big else 8))
    for kU in (0.4, 0.7, 1.0, 1.3) if big else (0.6,):
        for kn in (-0.7, 0.0, 0.5, 1.0, 1.4) if big else (0.0, 1.0):
            for d in (-30.0, -15.0, 0.0, 15.0, 30.0) if big else (-20.0, 20.0):
                tests.append(CaptiveTest("drift", speed_ratio=kU, n_ratio=kn, delta_deg=d, samples=36 if big else 12))
    for ku in (0.4, 0.7, 1.0, -0.4, -0.7) if big else (0.7, -0.4):
        for kn in (0.0, 0.5, 1.0, 1.4) if big else (1.0,):
            for d in (-20.0, -10.0, 0.0, 10.0, 20.0) if big else (0.0, 15.0):
                tests.append(CaptiveTest("yaw", speed_ratio=ku, n_ratio=kn, delta_deg=d))
    for b in (-20.0, -10.0, 10.0, 20.0) if big else (-15.0, 15.0):
        for kn in (0.5, 1.0) if big else (1.0,):
            for d in (-10.0, 0.0, 10.0) if big else (0.0,):
                tests.append(CaptiveTest("drift_yaw", drift_deg=b, speed_ratio=0.7, n_ratio=kn, delta_deg=d))
    for ku in (1.3, 1.0, 0.5, 0.0, -0.3, -0.6) if big else (1.0, -0.3):
        for kn in (1.0, 0.5, -0.5, -1.0) if big else (1.0, -1.0):
            tests.append(CaptiveTest("rudder_sweep", speed_ratio=ku, n_ratio=kn, samples=29 if big else 15))
    return tests


def _dense() -> list:
    """About 2,000 tests: the paper's families on finer grids of their parameters (the planner's large pool)."""
    r = lambda x: float(round(x, 6))  # noqa: E731  (ratios written as the plan writes them)
    tests = [CaptiveTest("bollard", n_ratio=r(k)) for k in np.linspace(-1.5, 1.5, 31) if abs(k) > 1e-9]
    for ku in np.linspace(-0.8, 1.5, 31):
        for kn in np.linspace(-1.5, 1.5, 27):
            tests.append(CaptiveTest("straight", speed_ratio=r(ku), n_ratio=r(kn), samples=15))
    for kU in (0.3, 0.5, 0.7, 0.9, 1.1, 1.3):
        for kn in (-1.0, -0.5, 0.0, 0.5, 1.0, 1.2, 1.4):
            for d in np.linspace(-30.0, 30.0, 9):
                tests.append(CaptiveTest("drift", speed_ratio=kU, n_ratio=kn, delta_deg=r(d), samples=36))
    for ku in (-1.0, -0.7, -0.4, -0.2, 0.2, 0.4, 0.7, 1.0, 1.3):
        for kn in (-0.5, 0.0, 0.5, 1.0, 1.2, 1.4):
            for d in np.linspace(-30.0, 30.0, 9):
                tests.append(CaptiveTest("yaw", speed_ratio=ku, n_ratio=kn, delta_deg=r(d)))
    for b in (-30.0, -20.0, -10.0, -5.0, 5.0, 10.0, 20.0, 30.0):
        for kn in (0.0, 0.5, 1.0, 1.4):
            for d in (-20.0, -10.0, 0.0, 10.0, 20.0):
                tests.append(CaptiveTest("drift_yaw", drift_deg=b, speed_ratio=0.7, n_ratio=kn, delta_deg=d))
    for ku in (1.3, 1.0, 0.7, 0.5, 0.2, 0.0, -0.3, -0.6, -0.8):
        for kn in (1.4, 1.0, 0.5, -0.5, -1.0, -1.4):
            tests.append(CaptiveTest("rudder_sweep", speed_ratio=ku, n_ratio=kn, samples=29))
    return tests
