"""What each protocol condition means for the apparatus.

``assisted`` is driven by the study's online segmenter. The validity conditions are driven by the
simulator's ground truth so that they need no model and isolate the assistance itself from the
segmenter's errors: ``assisted_oracle`` (the largest effect the assistance can have, no delay),
``placebo`` (shown active in the same segments, never overriding: no effect can exist) and
``wrong_target`` (overrides toward a tilted orientation).
"""
from __future__ import annotations

from dataclasses import replace

from study.sim.config import AssistanceConfig

CONDITION_ASSISTANCE = {
    "unassisted": dict(mode="none"),
    "assisted": dict(mode="assist", source="segmenter"),
    "assisted_oracle": dict(mode="assist", source="oracle", prediction_delay_s=0.0),
    "placebo": dict(mode="placebo", source="oracle"),
    "wrong_target": dict(mode="wrong_target", source="oracle"),
}


def assistance_for(condition: str, base: AssistanceConfig) -> AssistanceConfig:
    """The assistance settings of ``condition``: the study's settings (blend, delay, yield) with
    the condition's mode and source."""
    try:
        return replace(base, **CONDITION_ASSISTANCE[condition])
    except KeyError:
        raise ValueError(f"condition {condition!r} is not one of "
                         f"{', '.join(CONDITION_ASSISTANCE)}") from None


def needs_segmenter(conditions) -> bool:
    return any(CONDITION_ASSISTANCE[c].get("source") == "segmenter" for c in conditions)
