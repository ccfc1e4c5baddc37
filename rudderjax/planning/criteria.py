"""Design criteria: what a plan minimises, given C = F^-1, the predicted covariance of a design with
information F (:mod:`.information`). Each is a strategy object; :meth:`Criterion.bind` fixes it on one
pool's information (its weights, matrix or target values):

* :class:`ARel` (``"A-rel"``): the mean over the *target* values of (SE_i / max(|theta_i|, 0.05))^2, the
  relative variance in the calibration's own identifiability measure (a value is identifiable when that
  ratio is below 5 %), the targets the values identifiable with the reference programme (the paper's);
* :class:`V` (``"V"``, the default): the mean predicted variance of the forces over every candidate's
  samples, in units of the noise (V- or I-optimality: tr(M C) with M the information of the whole pool
  per sample): the criterion for a plan that must *predict* the tests it leaves out;
* :class:`D` (``"D"``): -log det F (every parameter; a change of units does not change the choice);
* :class:`Ds` (``"Ds"``): log det C[T, T] for chosen coefficients T (glob patterns, e.g. ``"lateral.K_m"``):
  the other values are nuisance parameters.

The gain of adding a test (support S, factor R) to a design of covariance C, with K = I + R C_SS R^T:
D gains log det K; A-rel and V gain tr(K^-1 R G_SS R^T), G = C W C (V: G = C M C); Ds gains
log det K - log det(K - R H_SS R^T), H = C_:T C_TT^-1 C_T: (the matrix determinant lemma).
"""

from __future__ import annotations

import dataclasses
import fnmatch
from typing import ClassVar

import numpy as np

from ..parameters import IDENTIFIABLE_FLOOR, identifiable
from .information import Information

__all__ = [
    "Criterion",
    "ARel",
    "V",
    "D",
    "Ds",
    "BoundCriterion",
    "CRITERIA",
    "criterion_named",
    "reference_identifiable",
    "identifiable_values",
]


def reference_identifiable(info: Information, reference: Information | None = None) -> np.ndarray:
    """The values identifiable with the reference programme (default: every candidate of ``info`` once)."""
    ref = info if reference is None else reference
    C = np.linalg.inv(ref.total(np.ones(len(ref.tests))))
    return identifiable_values(ref, C)


def identifiable_values(info: Information, C: np.ndarray, counts=None) -> np.ndarray:
    """Per value: reached by the design's data (``counts`` of each candidate; default every one) and
    identifiable with the covariance ``C`` (:func:`rudderjax.parameters.identifiable`)."""
    se = np.sqrt(np.clip(np.diag(C), 0, None))
    reached = info.data_diagonal > 0 if counts is None else _reached(info, counts)
    return identifiable(se, info.theta) & reached


def _reached(info: Information, counts) -> np.ndarray:
    out = np.zeros(info.p, bool)
    for t in np.flatnonzero(np.asarray(counts)):
        out[info.support[t][np.any(info.factor[t] != 0, axis=0)]] = True
    return out


class Criterion:
    """A design criterion (module docstring): :meth:`bind` it to a pool's information."""

    name: ClassVar[str]

    def bind(self, info: Information, reference: Information | None = None) -> BoundCriterion:
        """The criterion on ``info`` (``reference``: the programme whose identifiable values it targets)."""
        raise NotImplementedError

    def value(self, b: BoundCriterion, C, F=None) -> float:
        raise NotImplementedError

    def second(self, b: BoundCriterion, C):
        """G (A-rel, V) or H (Ds) of the gain (module docstring); None for D."""
        return None

    def gain(self, K, Z):
        """The gains from K and Z = R G_SS R^T (stacks of them, or one pair)."""
        return np.trace(np.linalg.solve(K, Z), axis1=-2, axis2=-1)

    def gradient_matrix(self, b: BoundCriterion, C):
        """B of the criterion's gradient in a test's weight, -tr(R B_SS R^T) (the relaxed design)."""
        return self.second(b, C)

    def efficiency(self, plan: float, bound: float, q: int) -> float:
        """The plan's efficiency against a lower bound on every plan: bound / plan."""
        return bound / plan

    def counted(self, b: BoundCriterion) -> int:
        """The number of values the criterion counts."""
        return int(b.targets.size)


@dataclasses.dataclass(frozen=True)
class ARel(Criterion):
    """The mean relative variance of the values identifiable with the reference programme."""

    name: ClassVar[str] = "A-rel"

    def bind(self, info, reference=None):
        ident = reference_identifiable(info, reference)
        w = np.where(ident, 1.0 / np.maximum(np.abs(info.theta), IDENTIFIABLE_FLOOR) ** 2, 0.0)
        return BoundCriterion(self, w / max(int(ident.sum()), 1), np.flatnonzero(ident))

    def value(self, b, C, F=None):
        return float(np.sum(b.weights * np.diag(C)))

    def second(self, b, C):
        return (C * b.weights[None, :]) @ C

    def counted(self, b):
        return int(np.count_nonzero(b.weights))


@dataclasses.dataclass(frozen=True)
class V(Criterion):
    """The mean predicted variance of the forces over the pool's samples (the default)."""

    name: ClassVar[str] = "V"

    def bind(self, info, reference=None):
        M = info.total(np.ones(len(info.tests))) - info.prior
        return BoundCriterion(self, np.diag(M) > 0, np.arange(info.p), matrix=M / max(int(np.sum(info.samples)), 1))

    def value(self, b, C, F=None):
        return float(np.sum(b.matrix * C))

    def second(self, b, C):
        return C @ b.matrix @ C

    def counted(self, b):
        return int(np.count_nonzero(b.weights))


@dataclasses.dataclass(frozen=True)
class D(Criterion):
    """-log det F over every parameter."""

    name: ClassVar[str] = "D"

    def bind(self, info, reference=None):
        return BoundCriterion(self, np.zeros(info.p), np.arange(info.p))

    def value(self, b, C, F=None):
        return -float(np.linalg.slogdet(np.linalg.inv(C) if F is None else F)[1])

    def gain(self, K, Z):
        return np.linalg.slogdet(K)[1]

    def gradient_matrix(self, b, C):
        return C

    def efficiency(self, plan, bound, q):
        return float(np.exp(-(plan - bound) / q))


@dataclasses.dataclass(frozen=True)
class Ds(Criterion):
    """log det C[T, T] of the values of ``targets`` (glob patterns of coefficients, e.g. ``("lateral.K_m",)``)
    identifiable with the reference programme; the other values are nuisance parameters."""

    targets: tuple = ()
    name: ClassVar[str] = "Ds"

    def __post_init__(self):
        object.__setattr__(self, "targets", tuple(self.targets))
        if not self.targets:
            raise ValueError("criterion Ds needs the coefficients of interest (targets, e.g. ['lateral.K_m'])")

    def bind(self, info, reference=None):
        ident = reference_identifiable(info, reference)
        coefficient = [n.split("@")[0] for n in info.names]
        pick = np.asarray([any(fnmatch.fnmatchcase(c, pat) for pat in self.targets) for c in coefficient])
        if not pick.any():
            raise ValueError(
                f"no designed coefficient matches {list(self.targets)}; they are e.g. {sorted(set(coefficient))[:6]}"
            )
        pick &= ident
        if not pick.any():
            raise ValueError(f"no value of {list(self.targets)} is identifiable even with every candidate test")
        return BoundCriterion(self, np.zeros(info.p), np.flatnonzero(pick))

    def value(self, b, C, F=None):
        return float(np.linalg.slogdet(C[np.ix_(b.targets, b.targets)])[1])

    def second(self, b, C):
        T = b.targets
        return C[:, T] @ np.linalg.solve(C[np.ix_(T, T)], C[T, :])

    def gain(self, K, Z):
        return np.linalg.slogdet(K)[1] - np.linalg.slogdet(K - Z)[1]

    def efficiency(self, plan, bound, q):
        return float(np.exp(-(plan - bound) / q))


@dataclasses.dataclass(frozen=True)
class BoundCriterion:
    """A :class:`Criterion` on one pool's information: the weights of A-rel (per parameter, 0 off the
    targets), the target values (indices) and the matrix M of V."""

    criterion: Criterion
    weights: np.ndarray
    targets: np.ndarray
    matrix: np.ndarray | None = None

    @property
    def name(self) -> str:
        return self.criterion.name

    @property
    def q(self) -> int:
        """The number of values the criterion counts."""
        return self.criterion.counted(self)

    def value(self, C: np.ndarray, F: np.ndarray | None = None) -> float:
        return self.criterion.value(self, C, F)

    def second(self, C):
        return self.criterion.second(self, C)

    def gain(self, K, Z):
        return self.criterion.gain(K, Z)

    def gradient_matrix(self, C):
        return self.criterion.gradient_matrix(self, C)

    def efficiency(self, plan: float, bound: float) -> float:
        return self.criterion.efficiency(plan, bound, max(self.q, 1))


CRITERIA = {"A-rel": ARel, "V": V, "D": D, "Ds": Ds}
"""The criteria by the names files and the command line use."""


def criterion_named(name: str, targets=None) -> Criterion:
    """The criterion of a name of :data:`CRITERIA` (``targets`` for "Ds")."""
    if name not in CRITERIA:
        raise ValueError(f"criterion must be one of {list(CRITERIA)}, got {name!r}")
    return Ds(tuple(targets or ())) if name == "Ds" else CRITERIA[name]()
