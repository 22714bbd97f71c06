"""The NASA-TLX form a protocol declares: how ratings are recorded, whether they are weighted, and
whether the lab keeps the six ratings or only each block's score.

Shared by the protocol (``protocol.tlx``), the forms and the store (``study.tlx``,
``study.storage``), the import and the analysis (``analysis.schema``). A form is named by its
identifier ``WEIGHTING-RESOLUTION-RECORD`` (``weighted-step5-scales`` is the paper-and-pencil
manual: the default, and the form of every row stored without one):

- resolution: ``step5`` (0-100 in steps of 5, the 21-mark paper scale), ``step1`` (whole numbers
  0-100) or ``continuous`` (any number 0-100, e.g. a mark on a 100 mm line);
- weighting: ``weighted`` (the 15 pairwise comparisons; workload is the weighted workload
  WWL = sum(weight x rating) / 15) or ``raw`` (raw TLX: workload is the mean of the six ratings,
  no comparisons);
- record: ``scales`` (the six ratings, with the 15 comparisons when weighted) or ``score`` (only
  the block's workload score: its WWL when weighted, its raw TLX when raw).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional

from contracts.errors import require

RESOLUTIONS: tuple[str, ...] = ("step5", "step1", "continuous")
WEIGHTINGS: tuple[str, ...] = ("weighted", "raw")
RECORDS: tuple[str, ...] = ("scales", "score")
#: The rating grid of each resolution (None: any number in range).
STEPS: dict[str, Optional[int]] = {"step5": 5, "step1": 1, "continuous": None}
RATING_MAX = 100

#: Where a person's form is taken (``protocol.tlx.where``): on the participant's screen (the
#: station's window, the default) or at the experimenter's prompt. Not part of the form's identity:
#: both store the same form.
TLX_WHERE: tuple[str, ...] = ("participant_screen", "experimenter_prompt")
DEFAULT_TLX_WHERE = "participant_screen"

_RULES = {"step5": "0-100 in steps of 5", "step1": "whole numbers 0-100",
          "continuous": "any number from 0 to 100"}
_SCALE_TEXT = {"step5": "rated 0-100 in steps of 5 (the 21-mark paper scale)",
               "step1": "rated 0-100 in steps of 1",
               "continuous": "rated on a continuous 0-100 line"}


@dataclass(frozen=True)
class TlxFormDescription:
    """What a report says about the NASA-TLX form its workload figures come from.

    Attributes
    ----------
    form : str
        The form's identifier (``weighted-step5-scales``, ...).
    resolution, weighting, record : str
        As declared (see the module docstring).
    workload_measure : str
        The column the workload figures are: ``wwl`` (weighted) or ``raw_tlx`` (raw).
    workload_name : str
        That measure in words: ``weighted workload (WWL)`` or ``raw TLX``.
    sentence : str
        One sentence for a methods paragraph.
    """

    form: str
    resolution: str
    weighting: str
    record: str
    workload_measure: str
    workload_name: str
    sentence: str


@dataclass(frozen=True)
class TlxFormSpec:
    """A NASA-TLX form: ``resolution``, ``weighting`` and ``record`` (module docstring).

    Parameters
    ----------
    resolution : {"step5", "step1", "continuous"}
        How ratings are recorded.
    weighting : {"weighted", "raw"}
        Weighted by the 15 pairwise comparisons, or raw TLX.
    record : {"scales", "score"}
        The six ratings, or only the block's score.
    """

    resolution: str = "step5"
    weighting: str = "weighted"
    record: str = "scales"

    def __post_init__(self) -> None:
        require(self.resolution in RESOLUTIONS, "tlx.resolution", self.resolution,
                f"allowed: {', '.join(RESOLUTIONS)}")
        require(self.weighting in WEIGHTINGS, "tlx.weighting", self.weighting,
                f"allowed: {', '.join(WEIGHTINGS)}")
        require(self.record in RECORDS, "tlx.record", self.record,
                f"allowed: {', '.join(RECORDS)}")

    # -- identity --------------------------------------------------------------------------------
    @property
    def id(self) -> str:
        """``WEIGHTING-RESOLUTION-RECORD``, e.g. ``weighted-step5-scales``."""
        return f"{self.weighting}-{self.resolution}-{self.record}"

    @classmethod
    def from_id(cls, text: Any) -> "TlxFormSpec":
        """The form named ``text``; ``ValueError`` naming it and the allowed identifiers."""
        parts = str(text).strip().split("-")
        if len(parts) == 3 and parts[0] in WEIGHTINGS and parts[1] in RESOLUTIONS \
                and parts[2] in RECORDS:
            return cls(resolution=parts[1], weighting=parts[0], record=parts[2])
        raise ValueError(f"{text!r} is not a NASA-TLX form; allowed: {FORMS_ALLOWED}")

    @classmethod
    def from_mapping(cls, data: Optional[Mapping]) -> "TlxFormSpec":
        """The form of a stored protocol's ``tlx`` mapping (absent or None: the default)."""
        if not data:
            return cls()
        return cls(**{k: str(data[k]) for k in ("resolution", "weighting", "record")
                      if k in data})

    def to_dict(self) -> dict:
        return {"resolution": self.resolution, "weighting": self.weighting,
                "record": self.record}

    # -- what the form holds ---------------------------------------------------------------------
    @property
    def per_scale(self) -> bool:
        """The six ratings are recorded."""
        return self.record == "scales"

    @property
    def weighted(self) -> bool:
        return self.weighting == "weighted"

    @property
    def has_picks(self) -> bool:
        """The 15 pairwise comparisons are recorded (weighted, per scale)."""
        return self.weighted and self.per_scale

    @property
    def step(self) -> Optional[int]:
        """The rating grid (5, 1), or None for a continuous line."""
        return STEPS[self.resolution]

    @property
    def integer_ratings(self) -> bool:
        return self.step is not None

    @property
    def workload_measure(self) -> str:
        """The column of the workload figures: ``wwl`` or ``raw_tlx``."""
        return "wwl" if self.weighted else "raw_tlx"

    @property
    def workload_name(self) -> str:
        return "weighted workload (WWL)" if self.weighted else "raw TLX"

    @property
    def rating_rule(self) -> str:
        """What a rating may be, in words (``0-100 in steps of 5``)."""
        return _RULES[self.resolution]

    def rating_problem(self, value: Any) -> Optional[str]:
        """Why ``value`` is not a rating of this form (one phrase naming it), or None."""
        rule = f"(ratings are {self.rating_rule})"
        if isinstance(value, bool) or value is None or isinstance(value, str):
            return f"{value!r} is not a rating {rule}"
        try:
            x = float(value)
        except (TypeError, ValueError):
            return f"{value!r} is not a rating {rule}"
        if not math.isfinite(x):
            return f"{value!r} is not a rating {rule}"
        if self.step is not None and not x.is_integer():
            return f"{value!r} is not a whole number {rule}"
        shown = int(x) if x.is_integer() else x
        if not 0 <= x <= RATING_MAX:
            return f"{shown} is out of range (ratings run 0 to 100)"
        if self.step is not None and int(x) % self.step:
            return f"{shown} is not a multiple of {self.step} {rule}"
        return None

    def score_problem(self, value: Any) -> Optional[str]:
        """Why ``value`` is not a block's workload score (a number 0-100), or None."""
        if isinstance(value, bool) or value is None or isinstance(value, str):
            return f"{value!r} is not a {self.workload_name} score (a number from 0 to 100)"
        try:
            x = float(value)
        except (TypeError, ValueError):
            return f"{value!r} is not a {self.workload_name} score (a number from 0 to 100)"
        if not math.isfinite(x) or not 0 <= x <= RATING_MAX:
            return (f"{value!r} is out of range ({self.workload_name} scores run 0 to 100)")
        return None

    # -- in words --------------------------------------------------------------------------------
    def description(self) -> TlxFormDescription:
        """The form in words, for a report's methods paragraph."""
        scales = f"six subscales {_SCALE_TEXT[self.resolution]}"
        if self.per_scale and self.weighted:
            s = (f"Workload was measured with the NASA-TLX: {scales}, weighted by the 15 "
                 "pairwise comparisons; the workload figures are the weighted workload (WWL = "
                 "sum of weight x rating / 15).")
        elif self.per_scale:
            s = (f"Workload was measured with the raw NASA-TLX (no pairwise weighting): "
                 f"{scales}; the workload figures are the raw TLX (the mean of the six "
                 "ratings).")
        elif self.weighted:
            s = (f"Workload was measured with the NASA-TLX ({scales}, weighted by the 15 "
                 "pairwise comparisons) and recorded as one weighted workload (WWL) per block; "
                 "the workload figures are those WWLs (no subscale ratings or weights were "
                 "recorded).")
        else:
            s = (f"Workload was measured with the raw NASA-TLX ({scales}, no pairwise "
                 "weighting) and recorded as one raw TLX score per block; the workload figures "
                 "are those scores (no subscale ratings were recorded).")
        return TlxFormDescription(self.id, self.resolution, self.weighting, self.record,
                                  self.workload_measure, self.workload_name, s)


#: The paper-and-pencil manual's form: the default, and the form of rows stored without one.
DEFAULT_FORM = TlxFormSpec()
#: Every form's identifier.
FORM_IDS: tuple[str, ...] = tuple(f"{w}-{r}-{k}" for w in WEIGHTINGS for r in RESOLUTIONS
                                  for k in RECORDS)
FORMS_ALLOWED = (f"WEIGHTING-RESOLUTION-RECORD with WEIGHTING {'|'.join(WEIGHTINGS)}, "
                 f"RESOLUTION {'|'.join(RESOLUTIONS)}, RECORD {'|'.join(RECORDS)} "
                 f"(e.g. {DEFAULT_FORM.id})")
