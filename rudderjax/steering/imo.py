"""The IMO / classification check of the steering gear (SOLAS II-1/29) and the least torque that passes it.

At full speed ahead the rudder must go from 35 deg on one side to 30 deg on the other in at most 28 s
(and reach 35 deg there). :func:`imo_check` runs that manoeuvre through :func:`rudderjax.steering.simulate`
for both sides at once; :func:`min_passing_torque` finds the least Q_SG,max that passes, with
d time / d Q_SG,max from ``jax.grad`` through the run.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import as_real
from ..model import select_coefficients
from ..ship import Ship
from .dynamics import crossing_time, simulate
from .gear import KCS_L_PP, SteeringGear
from .inputs import RudderOrder, ShipMotion, no_failure

__all__ = ["full_speed_condition", "IMOResult", "imo_check", "MinTorque", "min_passing_torque"]

# The KCS example of sec. 5.3.3: service speed and self-propulsion point.
_KCS_FULL_SPEED = 12.35  # m/s, 24 knots
_KCS_ONE_MINUS_W_T = 0.645
_KCS_J_SELF_PROPULSION = 0.7


def full_speed_condition(
    ship: Ship, *, speed=None, J=_KCS_J_SELF_PROPULSION, one_minus_w_T=_KCS_ONE_MINUS_W_T
) -> tuple[float, float]:
    """Full-speed (u [m/s], n [1/s]) for the IMO check: n = u (1 - w_T) / (J D_P) at self-propulsion.

    Default speed: the KCS service speed of 24 knots = 12.35 m/s, Froude-scaled to the ship's L_pp;
    J = 0.7 near the KP505 self-propulsion point and 1 - w_T = 0.645 (the MMG value). For the
    full-scale KCS: n = 12.35 * 0.645 / (0.7 * 7.9) = 1.4405 1/s = 86.4 rpm.
    """
    u = _KCS_FULL_SPEED * math.sqrt(float(ship.L_pp) / KCS_L_PP) if speed is None else float(speed)
    return u, u * one_minus_w_T / (J * float(ship.propeller.D_P))


class IMOResult(NamedTuple):
    """The IMO / classification check of the steering gear (SOLAS II-1/29) for one or both sides.

    Attributes:
        time_35_to_30: time from the hard-over order until the rudder passes 30 deg on the other side [s]
            (inf if it never does).
        reaches_35: whether the rudder reaches 35 deg on the other side (within ``tol_deg``) and rests.
        passes: time <= 28 s and reaches_35.
        final_delta: rudder angle at the end of the run [rad].
        t, delta, rate: the run itself, time [s], rudder angle [rad] and rate [rad/s] (last axis: time).
    """

    time_35_to_30: jax.Array
    reaches_35: jax.Array
    passes: jax.Array
    final_delta: jax.Array
    t: jax.Array
    delta: jax.Array
    rate: jax.Array


class _IMOSetup(NamedTuple):
    """The numbers of an IMO run (SI, radians), traced."""

    u: jax.Array
    n: jax.Array
    hard_over: jax.Array
    target: jax.Array
    limit: jax.Array
    tol: jax.Array
    dt: jax.Array


def _imo_one(ship, c, gear, side, p: _IMOSetup, n_steps, torque_model) -> IMOResult:
    motion = ShipMotion.constant(u=p.u, n=p.n)
    start = side * p.hard_over
    order = RudderOrder(t=jnp.zeros(2, dtype=start.dtype), delta=jnp.stack([start, -start]), ramp=as_real(0.05))
    run = simulate(
        ship,
        c,
        gear,
        motion,
        order,
        no_failure(),
        delta0=start,
        dt=p.dt,
        n_steps=n_steps,
        save_every=1,
        torque_model=torque_model,
    )
    t30 = crossing_time(run.t, run.delta, -side * p.target)
    reaches = (jnp.abs(run.delta[-1] + start) < p.tol) & (jnp.abs(run.rate[-1]) < 0.1 * gear.max_rate)
    return IMOResult(t30, reaches, (t30 <= p.limit) & reaches, run.delta[-1], run.t, run.delta, run.rate)


_IMO_STATIC = ("n_steps", "torque_model")


@functools.partial(jax.jit, static_argnames=_IMO_STATIC)
def _imo_sides(ship, c, gear, sides, p, *, n_steps, torque_model) -> IMOResult:
    return jax.vmap(lambda side: _imo_one(ship, c, gear, side, p, n_steps, torque_model))(sides)


@functools.partial(jax.jit, static_argnames=_IMO_STATIC)
def _imo_torques(ship, c, gear, Qs, sides, p, *, n_steps, torque_model) -> IMOResult:
    def one(Q):
        g = eqx.tree_at(lambda x: x.Q_max, gear, Q)
        return jax.vmap(lambda side: _imo_one(ship, c, g, side, p, n_steps, torque_model))(sides)

    return jax.vmap(one)(Qs)


@functools.partial(jax.jit, static_argnames=_IMO_STATIC)
def _imo_time_and_grad(ship, c, gear, Q, sides, p, *, n_steps, torque_model):
    def slowest(Q):
        g = eqx.tree_at(lambda x: x.Q_max, gear, Q)
        return jnp.max(jax.vmap(lambda side: _imo_one(ship, c, g, side, p, n_steps, torque_model))(sides).time_35_to_30)

    return jax.value_and_grad(slowest)(Q)


def _imo_setup(u, n, hard_over_deg, target_deg, limit_s, tol_deg, dt) -> _IMOSetup:
    return _IMOSetup(
        u=as_real(u),
        n=as_real(n),
        hard_over=jnp.deg2rad(as_real(hard_over_deg)),
        target=jnp.deg2rad(as_real(target_deg)),
        limit=as_real(limit_s),
        tol=jnp.deg2rad(as_real(tol_deg)),
        dt=as_real(dt),
    )


def imo_check(
    ship: Ship,
    coefficients,
    gear: SteeringGear,
    *,
    u,
    n,
    sides=(1.0, -1.0),
    hard_over_deg=35.0,
    target_deg=30.0,
    limit_s=28.0,
    tol_deg=0.5,
    duration=40.0,
    dt=0.01,
    Q_max=None,
    torque_model: str = "5.3",
) -> IMOResult:
    """The IMO check at full speed (u [m/s], n [1/s], straight ahead): 35 deg -> 30 deg other side in <= 28 s.

    For each side in ``sides`` (+1: from +35 deg to -30 deg, -1: the mirror) the rudder starts at rest at
    hard over, is ordered hard over to the other side at t = 0 and is run for ``duration`` [s] (long
    enough to see whether it reaches and holds 35 deg on the other side, within ``tol_deg``). Batched
    over the sides with ``jax.vmap``; for ``jax.grad`` of the time see :func:`min_passing_torque`.
    ``Q_max`` [N m], a 1-D array, runs the check for each of these torques at once (``jax.vmap``).

    Returns:
        :class:`IMOResult` with a leading axis over ``sides`` (after one over ``Q_max`` if given).
    """
    p = _imo_setup(u, n, hard_over_deg, target_deg, limit_s, tol_deg, dt)
    kw = dict(n_steps=int(round(duration / dt)), torque_model=torque_model)
    c = select_coefficients(coefficients)
    if Q_max is not None:
        return _imo_torques(ship, c, gear, as_real(Q_max), as_real(sides), p, **kw)
    return _imo_sides(ship, c, gear, as_real(sides), p, **kw)


class MinTorque(NamedTuple):
    """The least Q_SG,max that passes the IMO check.

    Attributes:
        Q_min: least passing maximum torque [N m] (nan if none in the bracket passes).
        bracket: (largest failing, smallest passing) torque after the search [N m].
        time_at_Q_min: the 35 -> 30 time at Q_min [s] (the slower side).
        dtime_dQ: d(time)/d(Q_SG,max) at Q_min [s/(N m)], by ``jax.grad`` through the run.
        binding: "time" (the 28 s limit decides), "reach" (reaching 35 deg decides), "threshold" (the
            rudder only just gets past the torque peak) or "none" (no torque in the bracket passes).
    """

    Q_min: float
    bracket: tuple[float, float]
    time_at_Q_min: float
    dtime_dQ: float
    binding: str


class _Search(NamedTuple):
    """One IMO check with Q_SG,max left free: the three compiled evaluations the torque search needs."""

    ship: Ship
    c: object
    gear: SteeringGear
    sides: jax.Array
    p: _IMOSetup
    n_steps: int
    torque_model: str

    def passes(self, Qs) -> tuple[np.ndarray, np.ndarray]:
        """Whether every side passes at each torque of ``Qs`` [N m], and whether every side's 35 -> 30 time is
        within the limit there: one batched run."""
        kw = dict(n_steps=self.n_steps, torque_model=self.torque_model)
        res = _imo_torques(self.ship, self.c, self.gear, as_real(Qs), self.sides, self.p, **kw)
        return np.asarray(res.passes).all(axis=1), (np.asarray(res.time_35_to_30) <= np.asarray(self.p.limit)).all(axis=1)

    def at(self, Q) -> IMOResult:
        """The check at one torque Q [N m]."""
        g = eqx.tree_at(lambda x: x.Q_max, self.gear, as_real(Q))
        return _imo_sides(self.ship, self.c, g, self.sides, self.p, n_steps=self.n_steps, torque_model=self.torque_model)

    def time_and_grad(self, Q):
        """The slower side's 35 -> 30 time [s] at Q [N m] and its derivative d time / d Q [s/(N m)]."""
        kw = dict(n_steps=self.n_steps, torque_model=self.torque_model)
        return _imo_time_and_grad(self.ship, self.c, self.gear, as_real(Q), self.sides, self.p, **kw)


def _bracket(search: _Search, lo, hi, points, rounds):
    """Batched bisection: ``rounds`` times, run ``points`` torques over (lo, hi] and keep the interval between
    the largest failing and the smallest passing one. Returns (lo, hi, whether every side's time is within the
    limit at lo: None where lo was not run), or None if the bracket's upper end fails at first."""
    within_lo = None
    for r in range(rounds):
        Qs = np.linspace(lo, hi, points + 1)[1:]
        ok, within = search.passes(Qs)
        if r == 0 and not ok[-1]:
            return None
        first = int(np.argmax(ok))
        if first > 0:
            within_lo = bool(within[first - 1])
        lo, hi = (float(Qs[first - 1]) if first > 0 else lo), float(Qs[first])
    return lo, hi, within_lo


def _newton_on_time(search: _Search, Q, a, b, t, g, limit, newton_steps, time_tol):
    """Safeguarded Newton on time(Q) - limit within the bracket (a, b); a step that leaves it bisects."""
    for _ in range(newton_steps):
        if abs(float(t) - limit) < time_tol:
            break
        newton = Q - (float(t) - limit) / float(g) if np.isfinite(float(g)) and float(g) < 0 else np.nan
        Q = newton if a < newton < b else 0.5 * (a + b)
        t, g = search.time_and_grad(Q)
        if np.isfinite(float(t)) and float(t) <= limit:
            b = Q
        else:
            a = Q
    return Q, a, b, t, g


def _bisect_pass_fail(search: _Search, a, b, rel_tol, points):
    """Plain bisection on pass/fail until the bracket (a failing, b passing) is ``rel_tol`` wide.

    Each batched run takes the next ``depth`` steps at once: it runs the 2^depth - 1 midpoints the
    bisection can reach in them (the bracket's ``points`` torques, so the bracket's compiled program), and
    the walk down that tree is the sequential bisection's, midpoint for midpoint. A run of ``points``
    torques costs little more than one of a single torque (the steps of the simulation, not the batch,
    take the time), so this takes about a third of the runs.
    """
    depth = max(1, int(math.log2(points + 1)))
    while b - a > rel_tol * b:
        tree = {}  # the outcomes so far (True: passes) -> the midpoint the bisection runs next
        frontier = [((), a, b)]
        for _ in range(depth):
            grown = []
            for path, lo, hi in frontier:
                mid = 0.5 * (lo + hi)
                tree[path] = mid
                grown += [((*path, True), lo, mid), ((*path, False), mid, hi)]
            frontier = grown
        Qs = list(tree.values())
        ok, _ = search.passes(Qs + Qs[:1] * (points - len(Qs)))  # padded to the bracket's shape
        verdict = dict(zip(tree, ok.tolist()))
        path = ()
        for _ in range(depth):
            if not b - a > rel_tol * b:
                break
            if verdict[path]:
                b = tree[path]
            else:
                a = tree[path]
            path = (*path, verdict[path])
    return a, b


def min_passing_torque(
    ship: Ship,
    coefficients,
    gear: SteeringGear,
    *,
    u,
    n,
    Q_lo=0.0,
    Q_hi=10.0e6,
    points=12,
    rounds=3,
    newton_steps=8,
    time_tol=1e-6,
    rel_tol=1e-5,
    sides=(1.0, -1.0),
    hard_over_deg=35.0,
    target_deg=30.0,
    limit_s=28.0,
    tol_deg=0.5,
    duration=40.0,
    dt=0.01,
    torque_model: str = "5.3",
) -> MinTorque:
    """The least Q_SG,max [N m] that passes :func:`imo_check`: a batched bisection, then safeguarded Newton.

    Each of ``rounds`` rounds runs the check at ``points`` torques spread over the bracket (its upper
    end included) at once (``jax.vmap``) and keeps the interval between the largest failing and the
    smallest passing one (passing is assumed monotone in Q_SG,max). If the 28 s limit is what fails at
    the bracket's low end, Newton steps on time(Q) - 28 s follow, with d time / d Q from ``jax.grad``
    through the simulation; a step that leaves the bracket is replaced by a bisection step. The result
    is the root of time(Q) = 28 s, taken on its passing side: time = 28 s - ``time_tol`` / 2 (``binding``
    "time"). Where pass/fail changes without the time going through 28 s
    (reaching 35 deg decides: "reach"; or the time jumps from "never" to below 28 s: "threshold", which
    the hydraulic lock makes rare, since the rudder cannot coast past the peak of the water's torque), a plain
    bisection on pass/fail narrows the bracket to ``rel_tol`` and returns its passing end. The other
    arguments are those of :func:`imo_check`.
    """
    p = _imo_setup(u, n, hard_over_deg, target_deg, limit_s, tol_deg, dt)
    search = _Search(ship, select_coefficients(coefficients), gear, as_real(sides), p, int(round(duration / dt)), torque_model)
    limit = float(limit_s)
    bracket = _bracket(search, float(Q_lo), float(Q_hi), points, rounds)
    if bracket is None:
        return MinTorque(float("nan"), (float(Q_lo), float(Q_hi)), float("nan"), float("nan"), "none")
    lo, hi, reach_binds = bracket  # the bracket ran lo already, unless lo is still Q_lo
    if reach_binds is None:
        reach_binds = bool(jnp.all(search.at(lo).time_35_to_30 <= limit))
    Q, a, b = hi, lo, hi  # time(a) > limit (or the rudder never gets there), time(b) <= limit
    t = g = None  # the time and its derivative at Q: only Newton needs them there (the bisection ends with its own)
    if not reach_binds:
        t, g = search.time_and_grad(hi)
        Q, a, b, t, g = _newton_on_time(search, Q, a, b, t, g, limit, newton_steps, time_tol)
    binding = "reach" if reach_binds else "time"
    if not reach_binds and abs(float(t) - limit) < time_tol and np.isfinite(float(g)) and float(g) < 0:
        # land on the passing side of the root: time = limit - time_tol / 2 (a fraction of a N m more)
        Q = Q + (limit - 0.5 * time_tol - float(t)) / float(g)
        t, g = search.time_and_grad(Q)
    if reach_binds or not abs(float(t) - limit) < time_tol:
        # pass/fail changes without time(Q) going through 28 s (reaching 35 deg decides, or the time jumps
        # where the rudder only just gets past the torque peak): bisect on pass/fail to rel_tol
        binding = "reach" if reach_binds else "threshold"
        a, b = _bisect_pass_fail(search, a, b, rel_tol, points)
        Q = b
        t, g = search.time_and_grad(Q)
    return MinTorque(float(Q), (a, b), float(t), float(g), binding)
