"""NASA-TLX: the six subscales, the 15 pairwise comparisons, weights, WWL and raw TLX.

Follows the NASA TLX paper-and-pencil manual (Hart & Staveland; NASA Ames, 1986):

- six subscales, each rated 0-100 in steps of 5 (21 marks; on paper, (mark count - 1) x 5);
  endpoints Low/High, except Performance, which runs Good (0) to Poor (100): a low number means
  good performance;
- 15 pairwise comparisons (every pair of the six): the rater picks the member that contributed more
  to the workload of the task. A subscale's weight is how often it was picked (0-5); weights sum
  to 15;
- weighted workload ``WWL = sum(weight_i * rating_i) / 15``; raw TLX = mean of the six ratings.

That is the default form. A protocol may declare another (:mod:`contracts.tlx_form`): ratings in
steps of 1 or on a continuous line, the raw TLX without the comparisons, or only each block's
score; a :class:`TlxForm` is checked against the form it carries.

Digital practice (kept here): the pairs are shown in a random order with random sides, and all 15
picks are stored (with the order and side shown), not only the tallies.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Optional

import numpy as np

from contracts.tlx import SCALES
from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec
from study.errors import UserError

FORM_VERSION = 1


@dataclass(frozen=True)
class Subscale:
    key: str
    name: str
    #: The one-line question of the official form.
    question: str
    #: The manual's description of the subscale.
    definition: str
    low: str
    high: str


SUBSCALES: tuple[Subscale, ...] = (
    Subscale("mental", "Mental Demand", "How mentally demanding was the task?",
             "How much mental and perceptual activity was required (thinking, deciding, "
             "calculating, remembering, looking, searching)?", "Low", "High"),
    Subscale("physical", "Physical Demand", "How physically demanding was the task?",
             "How much physical activity was required (pushing, pulling, turning, controlling, "
             "activating)?", "Low", "High"),
    Subscale("temporal", "Temporal Demand", "How hurried or rushed was the pace of the task?",
             "How much time pressure did you feel due to the rate or pace at which the task "
             "elements occurred?", "Low", "High"),
    Subscale("performance", "Performance",
             "How successful were you in accomplishing what you were asked to do?",
             "How satisfied were you with your performance in accomplishing the goals of the "
             "task?", "Good", "Poor"),
    Subscale("effort", "Effort",
             "How hard did you have to work to accomplish your level of performance?",
             "How hard did you have to work (mentally and physically) to accomplish your level "
             "of performance?", "Low", "High"),
    Subscale("frustration", "Frustration",
             "How insecure, discouraged, irritated, stressed and annoyed were you?",
             "How insecure, discouraged, irritated, stressed and annoyed versus secure, "
             "gratified, content, relaxed and complacent did you feel during the task?",
             "Low", "High"),
)
KEYS: tuple[str, ...] = tuple(s.key for s in SUBSCALES)
assert KEYS == SCALES, "the form's subscales are the contract's (contracts.tlx.SCALES)"
BY_KEY: dict[str, Subscale] = {s.key: s for s in SUBSCALES}

#: The 15 unordered pairs, in canonical order (as ``(key_a, key_b)`` with a before b in ``KEYS``).
PAIRS: tuple[tuple[str, str], ...] = tuple(itertools.combinations(KEYS, 2))
N_PAIRS = len(PAIRS)


class TlxError(UserError, ValueError):
    """A value that cannot be part of a NASA-TLX form; the message names it and what is allowed."""


def check_rating(key: str, value, spec: TlxFormSpec = DEFAULT_FORM) -> int | float:
    """Return ``value`` as a rating of form ``spec`` (an int on a grid, a float on a continuous
    line), or raise :class:`TlxError` naming it and what is allowed."""
    if isinstance(value, np.generic):
        value = value.item()
    problem = spec.rating_problem(value)
    if problem:
        raise TlxError(f"{key}: {problem}")
    return int(value) if spec.integer_ratings else float(value)


def check_score(value, spec: TlxFormSpec) -> float:
    """Return ``value`` as a block's workload score (WWL or raw TLX, 0-100), or raise
    :class:`TlxError` naming it."""
    if isinstance(value, np.generic):
        value = value.item()
    problem = spec.score_problem(value)
    if problem:
        raise TlxError(f"{spec.workload_measure}: {problem}")
    return float(value)


@dataclass(frozen=True)
class Pick:
    """One pairwise comparison as shown: ``order`` (1-15), the ``left`` and ``right`` subscale
    keys as displayed, and the ``chosen`` one."""

    order: int
    left: str
    right: str
    chosen: str

    @property
    def pair(self) -> frozenset:
        return frozenset((self.left, self.right))

    def to_dict(self) -> dict:
        return {"order": self.order, "left": self.left, "right": self.right,
                "chosen": self.chosen}

    @classmethod
    def from_dict(cls, d: Mapping) -> "Pick":
        return cls(int(d["order"]), str(d["left"]), str(d["right"]), str(d["chosen"]))


def presentation(rng: np.random.Generator) -> list[tuple[str, str]]:
    """The 15 pairs in a random order, each with a random side: ``[(left, right), ...]``."""
    order = rng.permutation(N_PAIRS)
    flips = rng.integers(0, 2, size=N_PAIRS)
    out = []
    for i, flip in zip(order, flips):
        a, b = PAIRS[int(i)]
        out.append((b, a) if flip else (a, b))
    return out


def presentation_rng(study_seed: int, participant_index: int, block: int) -> np.random.Generator:
    """The Generator of the pair order and sides shown to a participant for one block's form."""
    return np.random.default_rng([int(study_seed), int(participant_index), int(block), 0x71A])


def check_picks(picks: Iterable[Pick]) -> list[Pick]:
    """Every one of the 15 pairs exactly once, each pick one of its pair's members."""
    picks = list(picks)
    seen: dict[frozenset, int] = {}
    for p in picks:
        for k in (p.left, p.right, p.chosen):
            if k not in BY_KEY:
                raise TlxError(f"pick {p.order}: {k!r} is not a subscale ({', '.join(KEYS)})")
        if p.left == p.right:
            raise TlxError(f"pick {p.order}: a pair needs two different subscales, not "
                           f"{p.left!r} twice")
        if p.chosen not in (p.left, p.right):
            raise TlxError(f"pick {p.order}: chosen {p.chosen!r} is not in its pair "
                           f"({p.left} / {p.right})")
        if p.pair in seen:
            raise TlxError(f"pick {p.order}: the pair {p.left} / {p.right} already appears as "
                           f"pick {seen[p.pair]}")
        seen[p.pair] = p.order
    missing = [f"{a} / {b}" for a, b in PAIRS if frozenset((a, b)) not in seen]
    if missing:
        raise TlxError(f"the 15 pairwise comparisons are incomplete; missing: {', '.join(missing)}")
    orders = sorted(p.order for p in picks)
    if orders != list(range(1, N_PAIRS + 1)):
        raise TlxError(f"pick orders must be 1 to 15, each once (got {orders})")
    return sorted(picks, key=lambda p: p.order)


def weights_from_picks(picks: Iterable[Pick]) -> dict[str, int]:
    w = {k: 0 for k in KEYS}
    for p in picks:
        w[p.chosen] += 1
    return w


def weighted_workload(ratings: Mapping[str, float], weights: Mapping[str, int]) -> float:
    """WWL = sum(weight x rating) / 15."""
    return sum(int(weights[k]) * ratings[k] for k in KEYS) / 15.0


def raw_tlx(ratings: Mapping[str, float]) -> float:
    """Raw TLX: the unweighted mean of the six ratings."""
    return sum(ratings[k] for k in KEYS) / len(KEYS)


@dataclass(frozen=True)
class TlxForm:
    """A complete, valid NASA-TLX form of the form ``spec`` (validated on creation).

    Per scale: the six ``ratings``, and the 15 ``picks`` when weighted (none for the raw TLX).
    Score only: no ratings or picks, the block's ``score`` (its WWL when weighted, its raw TLX
    when raw). ``weights``, ``wwl`` and ``raw_tlx`` are derived; those the form does not have
    are None.
    """

    ratings: Mapping[str, float]
    picks: tuple[Pick, ...] = ()
    spec: TlxFormSpec = DEFAULT_FORM
    score: Optional[float] = None
    weights: Optional[Mapping[str, int]] = field(init=False)
    wwl: Optional[float] = field(init=False)
    raw_tlx: Optional[float] = field(init=False)

    def __post_init__(self) -> None:
        spec = self.spec
        if not isinstance(spec, TlxFormSpec):
            raise TypeError("spec must be a contracts.tlx_form.TlxFormSpec")
        picks = tuple(self.picks)
        if not spec.per_scale:
            if self.ratings or picks:
                raise TlxError(f"the NASA-TLX form {spec.id} records only the block's "
                               f"{spec.workload_name}, not ratings or pairwise comparisons")
            score = check_score(self.score, spec)
            object.__setattr__(self, "picks", ())
            object.__setattr__(self, "score", score)
            object.__setattr__(self, "weights", None)
            object.__setattr__(self, "wwl", score if spec.weighted else None)
            object.__setattr__(self, "raw_tlx", None if spec.weighted else score)
            return
        if self.score is not None:
            raise TlxError(f"the NASA-TLX form {spec.id} records the six ratings, not a score")
        unknown = set(self.ratings) - set(KEYS)
        if unknown:
            raise TlxError(f"unknown subscale(s) {', '.join(sorted(unknown))}; subscales: "
                           f"{', '.join(KEYS)}")
        missing = [k for k in KEYS if k not in self.ratings]
        if missing:
            raise TlxError(f"ratings missing for: {', '.join(missing)}")
        ratings = {k: check_rating(k, self.ratings[k], spec) for k in KEYS}
        object.__setattr__(self, "ratings", ratings)
        object.__setattr__(self, "raw_tlx", raw_tlx(ratings))
        if not spec.has_picks:
            if picks:
                raise TlxError(f"the raw TLX ({spec.id}) has no pairwise comparisons; got "
                               f"{len(picks)} pick(s)")
            object.__setattr__(self, "picks", ())
            object.__setattr__(self, "weights", None)
            object.__setattr__(self, "wwl", None)
            return
        picks = tuple(check_picks(picks))
        weights = weights_from_picks(picks)
        assert sum(weights.values()) == N_PAIRS
        object.__setattr__(self, "picks", picks)
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "wwl", weighted_workload(ratings, weights))

    @classmethod
    def score_only(cls, score: float, spec: TlxFormSpec) -> "TlxForm":
        """A score-only form: the block's WWL (weighted) or raw TLX (raw)."""
        return cls({}, (), spec, score)

    def to_dict(self) -> dict:
        return {"form_version": FORM_VERSION, "tlx_form": self.spec.id,
                "ratings": dict(self.ratings), "picks": [p.to_dict() for p in self.picks],
                "weights": None if self.weights is None else dict(self.weights),
                "wwl": self.wwl, "raw_tlx": self.raw_tlx}

    @classmethod
    def from_parts(cls, ratings: Mapping[str, float], picks_data: Iterable[Mapping], *,
                   spec: TlxFormSpec = DEFAULT_FORM, score: Optional[float] = None
                   ) -> "TlxForm":
        return cls(dict(ratings), tuple(Pick.from_dict(d) for d in picks_data), spec, score)

    def pick_for(self, a: str, b: str) -> Optional[str]:
        key = frozenset((a, b))
        for p in self.picks:
            if p.pair == key:
                return p.chosen
        return None

    def with_rating(self, key: str, value) -> "TlxForm":
        if not self.spec.per_scale:
            raise TlxError(f"the NASA-TLX form {self.spec.id} has no ratings; correct its "
                           f"{self.spec.workload_measure}")
        if key not in BY_KEY:
            raise TlxError(f"{key!r} is not a subscale ({', '.join(KEYS)})")
        r = dict(self.ratings)
        r[key] = value
        return TlxForm(r, self.picks, self.spec)

    def with_pick(self, order: int, chosen: str) -> "TlxForm":
        if not self.spec.has_picks:
            raise TlxError(f"the NASA-TLX form {self.spec.id} has no pairwise comparisons")
        picks = list(self.picks)
        for i, p in enumerate(picks):
            if p.order == order:
                picks[i] = Pick(p.order, p.left, p.right, chosen)
                return TlxForm(dict(self.ratings), tuple(picks), self.spec)
        raise TlxError(f"there is no pick {order} (picks are numbered 1 to 15)")

    def with_score(self, value) -> "TlxForm":
        if self.spec.per_scale:
            raise TlxError(f"the NASA-TLX form {self.spec.id} records the six ratings; its "
                           f"{self.spec.workload_measure} follows from them")
        return TlxForm.score_only(value, self.spec)

    def summary_lines(self) -> list[str]:
        if not self.spec.per_scale:
            return [f"  {self.spec.workload_name} {self.score:.2f}"]
        if self.weights is None:
            lines = [f"  {'subscale':<16} rating"]
            for s in SUBSCALES:
                lines.append(f"  {s.name:<16} {_shown(self.ratings[s.key]):>6}")
            lines.append(f"  raw TLX {self.raw_tlx:.2f}")
            return lines
        lines = [f"  {'subscale':<16} rating  weight"]
        for s in SUBSCALES:
            lines.append(f"  {s.name:<16} {_shown(self.ratings[s.key]):>6}  "
                         f"{self.weights[s.key]:>6}")
        lines.append(f"  weighted workload (WWL) {self.wwl:.2f}   raw TLX {self.raw_tlx:.2f}")
        return lines


def _shown(x: float) -> str:
    """A rating as typed: 55, or 42.5 on a continuous line."""
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def compare_forms(a: TlxForm, b: TlxForm) -> list[str]:
    """Differences between two entries of the same paper form, one readable line each (empty when
    they agree). Ratings (or, for a score-only form, the score) and the pick for each pair are
    compared; so are the order and sides a pair was printed in, since those are transcribed from
    the same sheet."""
    out = []
    if not a.spec.per_scale:
        if a.score != b.score:
            m = a.spec.workload_measure
            out.append(f"{m}: entry 1 = {a.score:g}, entry 2 = {b.score:g} (correct the wrong "
                       f"one with field={m})")
        return out
    for k in KEYS:
        if a.ratings[k] != b.ratings[k]:
            out.append(f"{k}: entry 1 = {_shown(a.ratings[k])}, entry 2 = "
                       f"{_shown(b.ratings[k])} (correct the wrong one with field={k})")
    bpicks = {p.pair: p for p in b.picks}
    for pa in a.picks:
        pb = bpicks[pa.pair]
        if pa.chosen != pb.chosen:
            out.append(f"pair {pa.left} / {pa.right}: entry 1 picked {pa.chosen}, entry 2 picked "
                       f"{pb.chosen} (correct the wrong one with field=pick{pa.order} for entry "
                       f"1, field=pick{pb.order} for entry 2)")
        elif (pa.order, pa.left) != (pb.order, pb.left):
            out.append(f"pair {pa.left} / {pa.right}: entry 1 has it as pick {pa.order} "
                       f"({pa.left} left), entry 2 as pick {pb.order} ({pb.left} left)")
    return out
