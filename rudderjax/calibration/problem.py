"""The calibration problem: the residuals of one ship, knot layout, torque model and loss, compiled once.

Residuals are (model - measured) / sd(measured) per component over the fitting samples (weight 0
where a component was not measured, and on the padding), optionally through a Huber loss, followed
by the smoothness rows ``smoothness x smooth_factor x (theta[i-1] - 2 theta[i] + theta[i+1])`` of
every periodic table. The parameters are unconstrained (:func:`rudderjax.parameters.constrain`).

The compiled functions are module-level and take the ship and the layout's structure as arguments:
JAX's own compilation cache shares them between every problem of the same structure (a second fit
in the same process, another ukc, another ship of the same layout) without a cache of ours.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy import sparse

from ..parameters import constrain, parameters, unconstrain
from ..ship import Ship
from .probes import ProbePattern, probe_pass
from .residuals import dense_jacobian, dtheta_dz, forces, residuals

__all__ = ["Problem", "Rebuild"]


@dataclasses.dataclass(frozen=True)
class Rebuild:
    """The coefficient set of a parameter vector on a fixed layout: a static (hashable) argument of the
    compiled functions (the layout's tree structure, with its knots, and where each leaf lies in theta)."""

    treedef: object
    slices: tuple

    @classmethod
    def of(cls, layout) -> Rebuild:
        theta, _, rebuild = parameters(layout)
        # each leaf of the layout is one parameter array; find its slice of theta by rebuilding from a ramp
        ramp = rebuild(jnp.arange(theta.size, dtype=float))
        leaves, treedef = jax.tree_util.tree_flatten(ramp)
        slices = []
        for leaf in leaves:
            a = np.asarray(leaf)
            start = int(a.ravel()[0]) if a.size else 0
            assert np.array_equal(a.ravel(), np.arange(start, start + a.size))
            slices.append((start, start + a.size, a.shape))
        return cls(treedef=treedef, slices=tuple(slices))

    def __call__(self, theta):
        return jax.tree_util.tree_unflatten(self.treedef, [theta[a:b].reshape(shape) for a, b, shape in self.slices])


class Problem:
    """The residuals and Jacobians of one ship, coefficient layout, torque model and loss.

    Args:
        ship: the ship (its propeller, rudder and open water; its own coefficient sets are not used).
        layout: the coefficient set whose knots and structure the parameters take (its values are
            the default start).
        torque_model: "2.9", "5.3", "5.12" or "combined".
        smoothness: weight of the second-difference penalty; huber: Huber threshold (None = least squares).
        prior: None, or prior rows ``(idx, U, mu)``: ``U (theta[idx] - mu)`` after the smoothness rows (the
            thrust's information on the w_T knots it identifies, :func:`rudderjax.calibration.wake.thrust_prior`).

    The residual arguments ``args`` are (pts, meas, w, scale, smooth_factor), see
    :func:`rudderjax.calibration.campaign_arrays`. The compiled functions take the ship and the
    parameters as arguments, so a problem with other ship values or another start compiles nothing new;
    the samples' count is part of the compiled shape (see ``pad_to`` of :class:`rudderjax.calibration.Staged`).
    """

    def __init__(self, ship: Ship, layout, *, torque_model: str = "5.3", smoothness: float = 0.01, huber=None, prior=None):
        # the compiled functions get the ship without its own coefficient sets, which they never read:
        # fewer leaves to pass per call (96 -> 16 for the KCS), as a residual is called hundreds of times
        self.ship = eqx.tree_at(lambda s: s.coefficients, ship, replace=None)
        self.layout = layout
        _, self.index, _ = parameters(layout)
        self.kind = self.index.constraints()
        self.smooth = self.index.smoothness_rows()
        self.smoothness, self.torque_model, self.huber = float(smoothness), torque_model, huber
        self._static = dict(rebuild=Rebuild.of(layout), torque_model=torque_model, smoothness=self.smoothness, huber=huber)
        self._kind, self._smooth = jnp.asarray(self.kind), jnp.asarray(self.smooth)
        idx, U, mu = (np.zeros(0, int), np.zeros((0, 0)), np.zeros(0)) if prior is None else prior
        self.prior_idx, self.prior_U, self.prior_mu = np.asarray(idx, int), np.asarray(U, float), np.asarray(mu, float)
        self._prior = (jnp.asarray(self.prior_idx), jnp.asarray(self.prior_U), jnp.asarray(self.prior_mu))
        self.pattern = None

    @property
    def n_prior(self) -> int:
        """The number of prior rows (after the data and smoothness rows)."""
        return int(self.prior_U.shape[0])

    @property
    def names(self) -> list:
        return self.index.names

    def forward(self, z) -> np.ndarray:
        """theta of the unconstrained z."""
        return np.asarray(constrain(jnp.asarray(z), self._kind))

    def inverse(self, theta) -> np.ndarray:
        """z of theta."""
        return unconstrain(theta, self.kind)

    def dtheta_dz(self, z) -> np.ndarray:
        return np.asarray(dtheta_dz(jnp.asarray(z), self._kind))

    def coefficients(self, z):
        """The coefficient set at z."""
        return self._static["rebuild"](constrain(jnp.asarray(z), self._kind))

    def model(self, z, pts):
        """The model's rows at the operating points ``pts`` (5 x N, or 6 x N with the frame angle), 3 x N:
        (F_X, F_Y, F_Q), each sample's pair in its measured frame (:func:`measured_frame`)."""
        s = self._static
        return forces(
            self.ship, jnp.asarray(z), self._kind, jnp.asarray(pts), rebuild=s["rebuild"], torque_model=s["torque_model"]
        )

    def residuals(self, z, *args):
        return residuals(self.ship, jnp.asarray(z), self._kind, self._smooth, self._prior, *args, **self._static)

    def jacobian_dense(self, z, *args):
        """The residual Jacobian in z by ``jax.jacfwd`` (the reference for :meth:`jacobian_sparse`)."""
        return dense_jacobian(self.ship, jnp.asarray(z), self._kind, self._smooth, self._prior, *args, **self._static)

    def set_pattern(self, pts, columns):
        """Prepare the Jacobian for the operating points ``pts`` (5 or 6 x N): only ``columns`` (bool) are computed."""
        self.pattern = ProbePattern(self.index, self.layout, pts, self.ship, self.smooth, columns, prior=self.prior_idx)

    def jacobian_sparse(self, z, *args) -> sparse.csc_matrix:
        """The residual Jacobian (rows x parameters) in z, sparse (CSC), from the probes of
        :class:`ProbePattern`; columns outside the pattern's ``columns`` are zero."""
        pr, s = self.pattern, self._static
        data, g, alpha, dtheta_dz = probe_pass(
            self.ship,
            jnp.asarray(z),
            self._kind,
            pr.seeds,
            pr.fixed,
            *args[:4],
            rebuild=s["rebuild"],
            torque_model=s["torque_model"],
            huber=s["huber"],
            groups=pr.groups,
        )
        return pr.assemble(np.array(data), g, alpha, np.asarray(dtheta_dz), float(args[-1]), self.smoothness, self.prior_U)

    def jacobian(self, z, *args) -> np.ndarray:
        """:meth:`jacobian_sparse` as a dense array."""
        return self.jacobian_sparse(z, *args).toarray()
