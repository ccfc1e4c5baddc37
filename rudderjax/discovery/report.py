"""The result of the discrepancy workflow."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..campaign import Campaign

__all__ = ["DiscoveryReport"]


@dataclasses.dataclass
class DiscoveryReport:
    """What :func:`rudderjax.discover` found at one ukc.

    Attributes:
        ukc: the under-keel clearance studied; base: the effects in the base model.
        gap_base, gap_final: the held-out gap (pooled rms of (modelled - measured)/sd over F_X, F_Y,
            F_Q) of the base and of the final model.
        localisation_base, localisation_final: bins carrying most of the residual (component, bin,
            share, mean_square, n), before and after.
        regions_base, regions_final: where the model lies systematically on one side of the measurements
            (:func:`rudderjax.discovery.localise.regions`), before and after.
        steps: per effect named, in order: effect (a pair joined by "+"), description, section, where,
            statistic, df, z, p_value (its score test), cv_before, cv_after (cross-validated error),
            gap_before, gap_after (held-out gap), ambiguous_with (candidates the data do not tell from
            it) and the score of every candidate at that step.
        rejected: the models cross-validated at the last step, none of which earned its place (effect,
            cv_before, cv_after, statistic).
        final: the effects of the final model (base included); unexplained: bins whose residual stays
            well above the noise.
        attribution: where more than one component was unexplained: per component the share of its
            mean squared residual that refitting the final model to it alone removes ("removed_alone"),
            the components whose misfit is another's and left the unexplained list ("collateral") and
            those whose misfit refitting alone does not halve ("own"; none: each fits alone, so one set
            of coefficients cannot fit them together, and all stay unexplained); empty otherwise.
        cv: the cross-validated error of the base model ("base"), of the grown one ("grown") and of the
            named one ("final"), the noise floor and the share of the base model's excess over the floor
            the grown one closes ("closed").
        partial: additions the selection made that are not named (records as in ``steps``, with
            "not_named": "a partial explanation" when together they closed less than the required share,
            "within the noise" when the base model was already within 25 % of the noise floor, "not
            confirmed by the held-out tests", or :data:`rudderjax.discovery.workflow.THRUST_PRIOR_REASON`
            when a growth with the thrust-identified w_T knots fitted within the thrust's information
            does not select it).
        maps: (label, predicted 3 x N) of the fitting samples after each step, for residual maps;
        samples: the fitting samples.
    """

    ukc: float
    base: list
    gap_base: float
    localisation_base: list
    steps: list
    rejected: list
    final: list
    gap_final: float
    unexplained: list
    localisation_final: list
    maps: list = dataclasses.field(repr=False)
    samples: Campaign = dataclasses.field(repr=False)
    cv: dict = dataclasses.field(default_factory=dict)
    partial: list = dataclasses.field(default_factory=list)
    regions_base: list = dataclasses.field(default_factory=list)
    regions_final: list = dataclasses.field(default_factory=list)
    attribution: dict = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict:
        """The report as a JSON-ready dict (everything but the maps and the samples)."""
        keys = [f.name for f in dataclasses.fields(self) if f.name not in ("maps", "samples")]
        return {k: _plain(getattr(self, k)) for k in keys}


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x
