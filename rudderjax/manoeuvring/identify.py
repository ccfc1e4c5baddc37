"""Identification of manoeuvring coefficients from a free-running trajectory, by gradient through the
simulation with optax (Adam, then L-BFGS).

The loss compares the simulated and the measured heading psi, yaw rate r, speed U and drift angle
beta at the measured times, each channel divided by the spread (standard deviation) of its
measurement so that the four weigh alike:

    L(theta) = sum_c w_c mean_t ((sim_c(t; theta) - meas_c(t)) / s_c)^2,   c in (psi, r, U, beta)

The chosen coefficients are named by their path in the :class:`~rudderjax.manoeuvring.ManoeuvringShip`
(``"hull.N_r"``, ``"interaction.a_H"``, ``"propeller.w_P0"``, ``"mmg_rudder.f_alpha"``,
``"coefficients.lateral.K_m"`` for a whole table). The ship's MMG rudder and thrust polynomial take part
when they are the ones simulated (``rudder=mship.mmg_rudder``, ``propeller=mship.mmg_thrust``; naming
their values otherwise is an error). The
optimiser moves an unconstrained z; the model sees theta through the constraints of
:mod:`rudderjax.parameters` (:func:`~rudderjax.parameters.constrain`): fractions t_P, w_P0, t_R and the
tables K_m, eta in (0, 1) by a sigmoid; the positive factors (a_H, f_alpha, epsilon, kappa, gamma_R,
zeta, k_H) by a softplus; everything else (the hull derivatives, lever arms) free, as theta_0 + s z with
s = max(|theta_0|, 0.01) so that every z is of order one.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree

from ..parameters import FREE, POSITIVE, UNIT_INTERVAL, constrain, unconstrain
from .integrate import Trajectory, simulate
from .propeller import MMGThrust
from .rudder import MMGRudder
from .ships import ManoeuvringShip

__all__ = ["IdentificationResult", "identify", "trajectory_loss"]

_UNIT = {"t_P", "w_P0", "t_R", "K_m", "eta"}
_POSITIVE = {"a_H", "f_alpha", "epsilon", "kappa", "gamma_R_pos", "gamma_R_neg", "zeta", "k_Hv", "k_Hr"}
CHANNELS = ("psi", "r", "U", "beta")


@dataclasses.dataclass
class IdentificationResult:
    """The fitted ship, the fitted and start values by name (floats, or lists for tables), the loss after
    each optimiser step, and the final loss."""

    ship: ManoeuvringShip
    values: dict
    start: dict
    history: list
    loss: float


def _getter(name: str):
    parts = name.split(".")

    def get(m):
        x = m
        for p in parts:
            x = getattr(x, p)
        return x.values if hasattr(x, "values") and hasattr(x, "knots") else x

    return get


def _kind(name: str) -> int:
    last = name.split(".")[-1]
    return UNIT_INTERVAL if last in _UNIT else POSITIVE if last in _POSITIVE else FREE


def _optimise(loss, z_flat, gradient, adam_steps, learning_rate, lbfgs_steps):
    """Adam, then L-BFGS with a backtracking line search, on ``loss`` from ``z_flat``, each step jitted;
    ``gradient`` "forward" (one tangent per parameter) or "reverse": (z, the loss before each step, the
    final loss)."""
    if gradient == "forward":

        def value_and_grad(zf):
            values, tangents = jax.vmap(lambda v: jax.jvp(loss, (zf,), (v,)))(jnp.eye(zf.size, dtype=zf.dtype))
            return values[0], tangents

    else:
        value_and_grad = jax.value_and_grad(loss)
    value_and_grad = jax.jit(value_and_grad)
    adam = optax.adam(learning_rate)
    lbfgs = optax.lbfgs(linesearch=optax.scale_by_backtracking_linesearch(max_backtracking_steps=30))

    @jax.jit
    def adam_step(zf, state, grad):
        updates, state = adam.update(grad, state, zf)
        return optax.apply_updates(zf, updates), state

    @jax.jit
    def lbfgs_step(zf, state, value, grad):
        updates, state = lbfgs.update(grad, state, zf, value=value, grad=grad, value_fn=loss)
        return optax.apply_updates(zf, updates), state

    history = []
    state = adam.init(z_flat)
    for _ in range(adam_steps):
        value, grad = value_and_grad(z_flat)
        z_flat, state = adam_step(z_flat, state, grad)
        history.append(float(value))
    state = lbfgs.init(z_flat)
    for _ in range(lbfgs_steps):
        value, grad = value_and_grad(z_flat)
        z_flat, state = lbfgs_step(z_flat, state, value, grad)
        history.append(float(value))
    return z_flat, history, float(value_and_grad(z_flat)[0])


_FITTED_COMPONENTS = (("mmg_rudder", "rudder", MMGRudder), ("mmg_thrust", "propeller", MMGThrust))


def _simulated_components(names, options) -> list:
    """The ship's MMG components whose values ``names`` fit: (field, option) pairs. Naming one of their
    values needs that kind of component in the simulation (``rudder=mship.mmg_rudder``): otherwise its
    values would not enter the loss, and their gradient would be 0 without a word."""
    out = []
    for field, option, kind in _FITTED_COMPONENTS:
        if any(n.startswith(field + ".") for n in names):
            if not isinstance(options.get(option), kind):
                raise ValueError(f"{field} values are fitted only where they are simulated: pass {option}=mship.{field}")
            out.append((field, option))
    return out


def _own(options, ship, fitted):
    """The simulation options with the fitted components replaced by those of ``ship`` (the values being fitted)."""
    return {**options, **{option: getattr(ship, field) for field, option in fitted}}


def _channels(traj):
    """psi, r, U, beta of a trajectory (arrays)."""
    U = jnp.sqrt(traj.u**2 + traj.v**2)
    return jnp.stack([traj.psi, traj.r, U, jnp.arctan2(-traj.v, traj.u)])


def trajectory_loss(simulated: Trajectory, measured, *, weights=(1.0, 1.0, 1.0, 1.0)):
    """The loss of the module docstring between a simulated :class:`Trajectory` and a measured one (any object
    with ``t, psi, r, u, v``), the simulation interpolated to the measured times."""
    t = jnp.asarray(measured.t)
    sim = jax.vmap(lambda c: jnp.interp(t, simulated.t, c))(_channels(simulated))
    meas = _channels(measured)
    scale = jnp.maximum(jnp.std(meas, axis=1), 1e-9)
    w = jnp.asarray(weights, dtype=sim.dtype)
    return jnp.sum(w * jnp.mean(((sim - meas) / scale[:, None]) ** 2, axis=1))


def identify(
    mship: ManoeuvringShip,
    measured,
    manoeuvre,
    names,
    *,
    u0=None,
    dt: float,
    n_steps: int,
    save_every: int = 1,
    adam_steps: int = 100,
    learning_rate: float = 0.02,
    lbfgs_steps: int = 30,
    weights=(1.0, 1.0, 1.0, 1.0),
    gradient: str = "forward",
    **options,
) -> IdentificationResult:
    """Fit the coefficients ``names`` of ``mship`` to a measured trajectory driven by ``manoeuvre``.

    Adam first (robust where the loss has kinks: the gamma_R and wake switches, the steering's tanh), then
    L-BFGS (optax.lbfgs with a backtracking line search on the loss) to polish; each step is jitted.

    Args:
        mship: the start (its values of ``names`` are the start of the fit).
        measured: the measured trajectory (``t, psi, r, u, v`` as arrays; a :class:`Trajectory` does).
        manoeuvre: the :class:`~rudderjax.manoeuvring.Manoeuvre` of the measurement (the same order and n).
        names: coefficient paths (module docstring).
        u0, dt, n_steps, save_every, options: as :func:`~rudderjax.manoeuvring.simulate`.
        adam_steps, learning_rate: the Adam phase; lbfgs_steps: the L-BFGS phase; weights: of the
            channels psi, r, U, beta.
        gradient: "forward" (forward mode, one tangent per parameter: cheaper to compile and to run for a
            few parameters) or "reverse".

    Returns:
        :class:`IdentificationResult`.
    """
    names = list(names)
    fitted = _simulated_components(names, options)
    getters = [_getter(n) for n in names]
    theta0 = [jnp.asarray(g(mship)) for g in getters]
    kinds = [_kind(n) for n in names]
    z_base = [jnp.asarray(unconstrain(np.asarray(t), k)) if k != FREE else t for t, k in zip(theta0, kinds)]
    scales = [jnp.maximum(jnp.abs(t), 0.01) for t in theta0]
    z_flat, unravel = ravel_pytree([jnp.zeros_like(t) for t in theta0])

    def build(zf):
        z = unravel(zf)
        values = [constrain(zb + zi, k) if k != FREE else zb + s * zi for zb, zi, k, s in zip(z_base, z, kinds, scales)]
        return eqx.tree_at(lambda m: [g(m) for g in getters], mship, values), values

    def loss(zf):
        ship, _ = build(zf)
        sim = simulate(ship, manoeuvre, u0=u0, dt=dt, n_steps=n_steps, save_every=save_every, **_own(options, ship, fitted))
        return trajectory_loss(sim, measured, weights=weights)

    if gradient not in ("forward", "reverse"):
        raise ValueError(f"gradient must be 'forward' or 'reverse', got {gradient!r}")
    z_flat, history, final = _optimise(loss, z_flat, gradient, adam_steps, learning_rate, lbfgs_steps)
    ship, values = build(z_flat)

    def host(x):
        x = np.asarray(x)
        return float(x) if x.ndim == 0 else x.tolist()

    return IdentificationResult(
        ship=ship,
        values={n: host(v) for n, v in zip(names, values)},
        start={n: host(t) for n, t in zip(names, theta0)},
        history=history,
        loss=final,
    )
