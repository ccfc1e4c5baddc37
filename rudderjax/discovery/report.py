"""The result of the discrepancy workflow: typed records; dicts only where the report is written
(:mod:`rudderjax.app.discovery_report`)."""

from __future__ import annotations

import dataclasses

from ..campaign import Campaign

__all__ = ["DiscoveryReport", "DiscoveryStep", "DiscoveryTrial", "DiscoveryCV"]


@dataclasses.dataclass(frozen=True)
class DiscoveryStep:
    """One addition of the selection (an effect, or a pair joined by "+"), named or not.

    Attributes:
        effect, description, section, where: the effect, its description and section of the paper, where it
            acts and where the residual lay before it (the largest shares, the largest systematic region).
        statistic, df, z, p_value: its score test at the model before it (of the pair's first effect).
        cv_before, cv_after: the cross-validated error before and with it.
        gap_before, gap_after: the held-out gap (tests outside the whole selection) before and with it.
        ambiguous_with: candidates the data do not tell from it (:data:`rudderjax.discovery.workflow.AMBIGUOUS_Z`).
        candidates: every candidate's score test at that step.
        not_named: None for a named step, else why not ("a partial explanation", "within the noise", "not
            confirmed by the held-out tests", :data:`rudderjax.discovery.workflow.THRUST_PRIOR_REASON`).
    """

    effect: str
    description: str
    section: str
    where: str
    statistic: float
    df: int
    z: float
    p_value: float
    cv_before: float
    cv_after: float
    gap_before: float
    gap_after: float
    ambiguous_with: list
    candidates: dict
    not_named: str | None = None


@dataclasses.dataclass(frozen=True)
class DiscoveryTrial:
    """A model cross-validated at the selection's last step: its effect (a pair joined by "+"), the
    cross-validated error before and with it, and its score test's statistic."""

    effect: str
    cv_before: float
    cv_after: float
    statistic: float


@dataclasses.dataclass(frozen=True)
class DiscoveryCV:
    """The cross-validated errors of the workflow: of the base model, of the grown one and of the named
    one, the noise floor, and the share of the base model's excess over the floor the grown one closes."""

    base: float
    grown: float
    final: float
    floor: float
    closed: float


@dataclasses.dataclass(frozen=True)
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
        steps: the named additions, in order (:class:`DiscoveryStep`).
        rejected: the models cross-validated at the last step, none of which earned its place
            (:class:`DiscoveryTrial`).
        final: the effects of the final model (base included); unexplained: bins whose residual stays
            well above the noise.
        attribution: where more than one component was unexplained: per component the share of its
            mean squared residual that refitting the final model to it alone removes ("removed_alone"),
            the components whose misfit is another's and left the unexplained list ("collateral") and
            those whose misfit refitting alone does not halve ("own"; none: each fits alone, so one set
            of coefficients cannot fit them together, and all stay unexplained); empty otherwise.
        cv: :class:`DiscoveryCV`.
        heldout_base, heldout_final: the statistics of the base and the final model's prediction of the
            held-out tests, per measured component (:func:`rudderjax.calibration.component_statistics`).
        partial: additions the selection made that are not named (:class:`DiscoveryStep` with ``not_named``).
        maps: (label, predicted 3 x N) of the fitting samples after each step, for residual maps;
        samples: the fitting samples.
        written: per component left unexplained, what the term search (:func:`rudderjax.discovery.terms.
            search_terms`) writes on the final model's residual: {"component", "terms" (each a written
            term's name, for ``rudderjax fit --term``), "amplitudes", "formula", "cv_before", "cv_after",
            "frequency", "ambiguous", "ranking"}; empty where nothing is unexplained.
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
    cv: DiscoveryCV | None = None
    partial: list = dataclasses.field(default_factory=list)
    heldout_base: dict = dataclasses.field(default_factory=dict)
    heldout_final: dict = dataclasses.field(default_factory=dict)
    regions_base: list = dataclasses.field(default_factory=list)
    regions_final: list = dataclasses.field(default_factory=list)
    attribution: dict = dataclasses.field(default_factory=dict)
    written: list = dataclasses.field(default_factory=list)
