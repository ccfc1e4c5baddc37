"""The results of a calibration: one ukc's fit (:class:`FitResult`), the grown model's summary
(:class:`GrowthSummary`) and a campaign's fits (:class:`CampaignFit`), as frozen records."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..coefficients import Coefficients, CoefficientsByUKC
from .schedule import GROWTH

__all__ = ["FitResult", "GrowthSummary", "CampaignFit"]


@dataclasses.dataclass(frozen=True)
class GrowthSummary:
    """The model a :class:`~rudderjax.calibration.schedule.Growth` fit chose (:attr:`FitResult.model`).

    Attributes:
        effects: the effects added to the plain model, in order.
        steps: the growth's :class:`rudderjax.calibration.growth.Step` records; rejected_last_step: the
            :class:`rudderjax.calibration.growth.Trial` records of its last round.
        cv_error: the final model's cross-validated error; cv_r2: its cross-validated R^2 per component.
        cv_base: the plain model's :class:`rudderjax.calibration.crossval.CVSummary`.
        folds: the cross-validation's folds; smoothness: the smoothness weight chosen.
        fitted_values: the rank of the data Jacobian along the model's directions (the values the data fix).
        left_at_null: the coefficients the model does not move (no evidence for them).
        at_bounds: the fitted values no ship has, {name: why} (empty: every value physical).
        locked_out: candidates the score test could not test at some step (cross-validated all the same).
        refused: models not added for values no ship has, {effects: {name: why}}.
        traded: models not added because they raise another component's error beyond its noise floor,
            {effects: [components]}.
        unreached: candidates no measured sample reaches (never tried).
        beyond_data: values no ship has among those no sample reaches (table knots beyond the data, set
            by the smoothness's extrapolation alone), {coefficient: why}.
        at_edge: fitted values the data reach at an edge of their range (:func:`rudderjax.parameters.
            at_range_edge`: an eta of 1, a K_m of 0 or 1, ...), {coefficient: why}.
    """

    effects: list
    steps: tuple
    rejected_last_step: tuple
    cv_error: float
    cv_r2: dict
    cv_base: object
    folds: int
    smoothness: float
    fitted_values: int
    left_at_null: list
    at_bounds: dict = dataclasses.field(default_factory=dict)
    locked_out: tuple = ()
    refused: dict = dataclasses.field(default_factory=dict)
    traded: dict = dataclasses.field(default_factory=dict)
    unreached: tuple = ()
    beyond_data: dict = dataclasses.field(default_factory=dict)
    at_edge: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class FitResult:
    """A fitted coefficient set with its uncertainty and statistics (one ukc).

    Attributes:
        coefficients: the fitted set (on the fit's knot layout).
        index: the parameters (:class:`rudderjax.parameters.ParameterIndex`); names: their display names.
        theta, stderr: fitted values and Gauss-Newton standard errors, per parameter.
        identifiable: per parameter, stderr < 5 % of max(|value|, 0.05).
        reasons: per parameter not identifiable (by display name), why.
        loss: final loss (sum of squared normalised residuals plus the smoothness penalty).
        stages: per start, per stage: name, loss after it, iterations.
        starts: per start: its name and final loss (for "growth" also "agrees": it reached the loss of an
            earlier start); same_loss: whether two starts agree (relative 1e-3).
        stats_fit, stats_heldout: :func:`regression_stats` per component, fitting and held-out samples.
        counts: samples used per component and those not measured; excluded: other exclusions by reason.
        wake: how w_T was obtained ("thrust identity" or "fitted") and the thrust-identity details.
        predicted: (F_X, F_Y, F_Q) modelled at every sample of this ukc (NaN-free), for plots.
        mask: the samples of this ukc in the campaign; heldout: which of those are held out.
        seconds: wall time of the fit.
        traces: per start, per stage: (seconds since the stage's first residual, loss) per accepted step.
        model: for the :class:`~rudderjax.calibration.schedule.Growth` schedule, the chosen model
            (:class:`GrowthSummary`); None otherwise.
        torque_model: the torque model to evaluate ``coefficients`` with (for the growth under "auto", the
            one its chosen torque terms amount to: :func:`rudderjax.calibration.schedule.torque_model_of`).
    """

    coefficients: Coefficients
    index: object
    names: list
    theta: np.ndarray
    stderr: np.ndarray
    identifiable: np.ndarray
    reasons: dict
    loss: float
    iterations: int
    converged: bool
    stages: list
    starts: list
    same_loss: bool
    stats_fit: dict
    stats_heldout: dict
    counts: dict
    excluded: dict
    wake: dict
    predicted: np.ndarray
    mask: np.ndarray
    heldout: np.ndarray
    seconds: float
    traces: list = dataclasses.field(default_factory=list, repr=False)
    model: GrowthSummary | None = None
    torque_model: str = "5.3"


@dataclasses.dataclass(frozen=True)
class CampaignFit:
    """Per-ukc fits of a campaign, with pooled statistics (:func:`rudderjax.calibration.component_statistics`);
    ``torque_model``: the one to evaluate ``coefficients`` with (the fits' where they agree, else "combined")."""

    coefficients: CoefficientsByUKC
    per_ukc: dict
    stats_fit: dict
    stats_heldout: dict
    n_samples: int
    torque_model: str
    seconds: float
    schedule: str = GROWTH
