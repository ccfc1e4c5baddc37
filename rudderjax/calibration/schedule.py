"""Fit schedules: :class:`Growth` (the default) or :class:`Staged` (every table value), the stages of a
staged calibration, what each frees and on which samples it fits them."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..campaign import FORCES
from ..kinematics import apparent_loading_angle, quadrant
from ..torque import TORQUE_TABLES

__all__ = [
    "Stage",
    "SCHEDULES",
    "BOLLARD_DEG",
    "TORQUE_TABLES",
    "torque_tables_used",
    "stage_mask",
    "Growth",
    "Staged",
    "GROWTH",
    "WAKE_SOURCES",
]

BOLLARD_DEG = 5.0
"""|eps*| (or |180 deg - |eps*||) below which a sample counts as bollard pull [deg]."""


@dataclasses.dataclass(frozen=True)
class Stage:
    """One stage of the staged fit: the parameters it frees, the samples and components it fits them on.

    Attributes:
        name: short name used in reports.
        samples: sample groups, any of "bollard" (|eps*| or 180 deg - |eps*| below 5 deg), "Q1",
            "Q2", "Q3", "Q4" (quadrants of (u, n)), or "all".
        free: glob patterns on the coefficients (e.g. "*.K_m", "torque.*", "w_T", "*").
        components: the force components whose residuals the stage fits.
        tied: move each longitudinal inflow coefficient together with its lateral counterpart (one
            shared inflow set): the lateral force, much the larger, fixes the shared shape first.
        smoothing: multiplier on the smoothness weight in this stage (graduated smoothing: a stiff
            first pass finds the overall shape of every table, later passes let the data sharpen it).
    """

    name: str
    samples: tuple
    free: tuple
    components: tuple = ("F_X", "F_Y")
    tied: bool = True
    smoothing: float = 1.0


_STIFF = 100.0
_GRADUATED = (
    Stage("shared set, smoothness x100", ("all",), ("*",), FORCES, smoothing=_STIFF),
    Stage("shared set, smoothness x10", ("all",), ("*",), FORCES, smoothing=10.0),
    Stage("shared set", ("all",), ("*",), FORCES),
    Stage("joint: longitudinal and lateral sets apart", ("all",), ("*",), FORCES, tied=False),
)
# The paper's order (sec. 4-5). Each stage keeps the samples of the stages before it, so that a
# table shared by several quadrants (K_m(delta) is used everywhere) is not pulled away from what the
# earlier samples fixed; it runs with stiff smoothing and is followed by the graduated passes.
_PAPER = (
    Stage("bollard pull: K_m(delta), delta0", ("bollard",), ("*.K_m", "*.delta0"), smoothing=_STIFF),
    Stage(
        "quadrant 1: zeta, eta, k_Hv, k_Hr, w_T",
        ("bollard", "Q1"),
        ("*.zeta", "*.eta", "*.k_Hv", "*.k_Hr", "w_T"),
        smoothing=_STIFF,
    ),
    Stage("quadrant 4: vortex-ring uplift", ("bollard", "Q1", "Q4"), ("*.uplift",), smoothing=_STIFF),
    Stage("quadrants 2 and 3: zeta, k_Hv, k_Hr, w_T", ("all",), ("*.zeta", "*.k_Hv", "*.k_Hr", "w_T"), smoothing=_STIFF),
    Stage("torque tables", ("all",), ("torque.*",), ("F_Q",), smoothing=_STIFF),
)
SCHEDULES = {
    "graduated": _GRADUATED,
    "paper": _PAPER + _GRADUATED,
    "joint": _GRADUATED[-1:],
}
"""Fit schedules (sequences of :class:`Stage`). Measured on synthetic KCS campaigns
(docs/guides/calibration.md): "graduated" (stiff-to-final smoothing on a shared longitudinal/lateral
set, then the sets apart) reaches the same loss from the null model as from the true coefficients;
"paper" (the paper's quadrant order first) and "joint" (everything at once) can stop in a worse
local minimum, which the second start then reports."""


def torque_model_of(effects) -> str:
    """The torque model a grown model fitted under "combined" amounts to (its other tables are at their
    null, 0): the (5.3) terms (``cp_loading``: c_P(eps*); ``torque_drift_yaw``, which (5.12) shares),
    the (5.12) terms (``torque_propulsion``: c_P(alpha), F_Q(eps*)), both ("combined") or none ((2.9))."""
    effects = set(effects)
    propulsion, loading = "torque_propulsion" in effects, bool({"cp_loading", "torque_drift_yaw"} & effects)
    if propulsion:
        return "combined" if "cp_loading" in effects else "5.12"
    return "5.3" if loading else "2.9"


def resolve_torque_model(torque_model: str, growth: bool) -> str:
    """The torque model a fit uses: "auto" is "combined" for the growth (the torque terms are then chosen by
    cross-validation like the effects, :func:`torque_model_of` names the result) and (5.3) for the
    full-table schedules; any other name as given."""
    if torque_model == "auto":
        return "combined" if growth else "5.3"
    if torque_model not in TORQUE_TABLES:
        raise ValueError(f"torque_model must be 'auto' or one of {list(TORQUE_TABLES)}, got {torque_model!r}")
    return torque_model


def torque_tables_used(torque_model: str) -> tuple:
    """Coefficients (``"torque.c_P_eps"``, ...) of the torque tables that enter the chosen torque model."""
    return tuple(f"torque.{t}" for t in TORQUE_TABLES[torque_model])


def stage_mask(groups, u, n, D_P) -> np.ndarray:
    """Samples (u [m/s], n [1/s]) in any of the sample ``groups`` of a :class:`Stage`."""
    e = np.asarray(apparent_loading_angle(jnp.asarray(u), jnp.asarray(n), D_P=D_P))
    q = np.asarray(quadrant(jnp.asarray(u), jnp.asarray(n)))
    masks = {
        "bollard": (np.abs(e) < np.deg2rad(BOLLARD_DEG)) | (np.pi - np.abs(e) < np.deg2rad(BOLLARD_DEG)),
        **{f"Q{k}": q == k for k in (1, 2, 3, 4)},
        "all": np.ones(u.shape, bool),
    }
    out = np.zeros(u.shape, bool)
    for g in groups:
        out |= masks[g]
    return out


GROWTH = "growth"
WAKE_SOURCES = ("auto", "thrust", "fit")


@dataclasses.dataclass(frozen=True)
class Growth:
    """The default schedule: the plain model grown by cross-validated effects
    (:mod:`rudderjax.calibration.growth`), then refitted from further starts until two agree
    (:func:`rudderjax.calibration.starts.grown_starts`). Its starts and its w_T (the thrust's information
    where T_P is measured) are its own: it takes no ``start``, ``huber`` or ``wake``.

    Attributes:
        terms: written terms (:class:`rudderjax.written_terms.Term`) the growth may add beside the library's
            effects, each a candidate of its own (its amplitude starts at 0), e.g. those the term search
            wrote (:func:`rudderjax.discovery.terms.search_terms`).
    """

    terms: tuple = ()

    @property
    def name(self) -> str:
        return GROWTH


@dataclasses.dataclass(frozen=True)
class Staged:
    """A full-table schedule: every table value fitted by staged Levenberg-Marquardt (module docstring).

    Attributes:
        name: the stages, a key of :data:`SCHEDULES` ("graduated", "paper", "joint").
        start: None (the ship's set), "null" (:data:`NULL_START` on the ship's knots) or a coefficient set.
        second_start: repeat the fit from a second start and compare the losses: True (null if the first
            start is not "null", else the ship's set), False, or a start as for ``start``.
        huber: Huber threshold on the normalised residuals (None: least squares).
        wake: "auto" (thrust identity when T_P is present), "thrust" (require T_P) or "fit".
        tol: per Levenberg-Marquardt run, the relative loss improvement that stops it.
        pad_to: pad the fitting samples to this length with zero weight (at least their count), so that
            fits of several ukc or held-out splits share one compilation (:func:`fit_campaign` pads every
            ukc to the largest); None: no padding (padding costs time in every residual).
    """

    name: str = "graduated"
    start: object = None
    second_start: object = True
    huber: float | None = None
    wake: str = "auto"
    tol: float = 1e-10
    pad_to: int | None = None

    def __post_init__(self):
        if self.name not in SCHEDULES:
            raise ValueError(f"Staged schedule must be one of {list(SCHEDULES)}, got {self.name!r}")
        if self.wake not in WAKE_SOURCES:
            raise ValueError(f"wake must be one of {WAKE_SOURCES}, got {self.wake!r}")
        if isinstance(self.start, str) and self.start != "null":
            raise ValueError(f"start must be None, 'null' or a coefficient set, got {self.start!r}")
