"""The settings an analysis ran with, as one typed, frozen value.

:func:`analysis.compare.analyse` takes an :class:`AnalysisSettings` and returns it with its
results (``Analysis.settings``), and every builder of what a reader sees (the methods
paragraphs, the results in brief, the tables' and figures' captions) takes that value: what the
code decided travels as data, and nothing is read back out of a row's note or a string. What
happened in each fit (which df a mixed model's t used, and why Satterthwaite's could not be
computed) travels as columns of the statistics table (``df_method``, ``df_fallback_reason``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec

from .schema import PRIMARY_COMPARISON, REFERENCE
from .stats import DEFAULT_MIXED_INFERENCE, DEFAULT_MIXED_RANDOM, MIXED_INFERENCE, check_random

#: The workload measures a primary family can hold.
WORKLOADS: tuple[str, ...] = ("wwl", "raw_tlx")


@dataclass(frozen=True)
class DeclaredExclusion:
    """An exclusion the caller declared (a withdrawn participant, a condition, block or trial),
    removed before the analysis and listed with its reason."""

    participant: str
    reason: str
    condition: str | None = None
    block: str | None = None
    trial: str | None = None


@dataclass(frozen=True)
class AnalysisSettings:
    """What the analysis was asked to do.

    Attributes
    ----------
    phase : str or None
        The phase analysed (``test``; None: every phase, familiarisation included).
    mixed : bool
        Whether the mixed model is fitted.
    mixed_inference : str
        How its condition effect is tested (:data:`analysis.stats.MIXED_INFERENCE`).
    mixed_random : str
        Its random structure (:data:`analysis.stats.MIXED_RANDOM`).
    tlx_form : TlxFormSpec
        The study's NASA-TLX form (its workload measure is the primary workload outcome).
    exclusions : tuple of DeclaredExclusion
        The declared exclusions.
    reference, primary_comparison : str
        The reference condition and the condition of the primary family.
    confidence, alpha, power : float
        Confidence of the intervals, alpha of the tests and the power of the sensitivity power.
    """

    phase: str | None = "test"
    mixed: bool = True
    mixed_inference: str = DEFAULT_MIXED_INFERENCE
    mixed_random: str = DEFAULT_MIXED_RANDOM
    tlx_form: TlxFormSpec = DEFAULT_FORM
    exclusions: tuple[DeclaredExclusion, ...] = field(default_factory=tuple)
    reference: str = REFERENCE
    primary_comparison: str = PRIMARY_COMPARISON
    confidence: float = 0.95
    alpha: float = 0.05
    power: float = 0.8

    def __post_init__(self) -> None:
        if self.mixed_inference not in MIXED_INFERENCE:
            raise ValueError(f"mixed_inference={self.mixed_inference!r} is invalid: allowed: "
                             f"{', '.join(MIXED_INFERENCE)}")
        check_random(self.mixed_random)
        if not isinstance(self.tlx_form, TlxFormSpec):
            raise TypeError("tlx_form must be a contracts.tlx_form.TlxFormSpec "
                            "(analysis.methods.as_tlx_form turns a stored mapping into one)")
        if not 0 < self.confidence < 1:
            raise ValueError(f"confidence={self.confidence!r} is invalid: allowed: between 0 and 1")

    @property
    def workload(self) -> str:
        """The primary workload outcome: ``wwl`` (weighted form) or ``raw_tlx`` (raw form)."""
        return self.tlx_form.workload_measure

    @property
    def primary_outcomes(self) -> tuple[str, str]:
        """The outcomes of the primary family: completion time and the workload measure."""
        return ("completion_time_s", self.workload)

    @property
    def confidence_pct(self) -> str:
        """``95%`` for a confidence of 0.95."""
        return f"{self.confidence * 100:g}%"


def declared_exclusions(rows) -> tuple[DeclaredExclusion, ...]:
    """Declared exclusions from the rows a caller has (mappings or a DataFrame's records with
    ``participant``, ``reason`` and optionally ``condition``, ``block``, ``trial``)."""
    out = []
    for r in rows:
        r = dict(r) if isinstance(r, Mapping) else dict(r._asdict())

        def text(k):
            v = r.get(k)
            return None if v is None or (isinstance(v, float) and v != v) else str(v)
        out.append(DeclaredExclusion(participant=str(r["participant"]), reason=str(r["reason"]),
                                     condition=text("condition"), block=text("block"),
                                     trial=text("trial")))
    return tuple(out)
