"""NASA-TLX: the six subscales, the 15 pairwise comparisons, weights, WWL and raw TLX.

Follows the NASA TLX paper-and-pencil manual (Hart & Staveland; NASA Ames, 1986):

- six subscales, each rated 0-100 in steps of 5 (21 marks; on paper, (mark count - 1) x 5);
  endpoints Low/High, except Performance, which runs Good (0) to Poor (100): a low number means
  good performance;
- 15 pairwise comparisons (every pair of the six): the rater picks the member that contributed more
  to the workload of the task. A subscale's weight is how often it was picked (0-5); weights sum
  to 15;
- weighted workload ``WWL = sum(weight_i * rating_i) / 15``; raw TLX = mean of the six ratings.

Digital practice (kept here): the pairs are shown in a random order with random sides, and all 15
picks are stored (with the order and side shown), not only the tallies.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Optional

import numpy as np

from contracts.tlx import SCALES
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
RATING_STEP = 5
RATING_MAX = 100


class TlxError(UserError, ValueError):
    """A value that cannot be part of a NASA-TLX form; the message names it and what is allowed."""


def check_rating(key: str, value) -> int:
    """Return ``value`` as an int rating, or raise :class:`TlxError` saying why it is not one."""
    if isinstance(value, bool) or value is None:
        raise TlxError(f"{key}: {value!r} is not a rating (0-100 in steps of 5)")
    if isinstance(value, float):
        if not value.is_integer():
            raise TlxError(f"{key}: {value!r} is not a whole number (ratings are 0-100 in steps "
                           "of 5)")
        value = int(value)
    if not isinstance(value, (int, np.integer)):
        raise TlxError(f"{key}: {value!r} is not a rating (0-100 in steps of 5)")
    value = int(value)
    if not 0 <= value <= RATING_MAX:
        raise TlxError(f"{key}: {value} is out of range (ratings run 0 to 100)")
    if value % RATING_STEP:
        raise TlxError(f"{key}: {value} is not a multiple of 5 (ratings are 0-100 in steps of 5)")
    return value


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


def weighted_workload(ratings: Mapping[str, int], weights: Mapping[str, int]) -> float:
    """WWL = sum(weight x rating) / 15."""
    return sum(int(weights[k]) * int(ratings[k]) for k in KEYS) / 15.0


def raw_tlx(ratings: Mapping[str, int]) -> float:
    """Raw TLX: the unweighted mean of the six ratings."""
    return sum(int(ratings[k]) for k in KEYS) / len(KEYS)


@dataclass(frozen=True)
class TlxForm:
    """A complete, valid NASA-TLX form: six ratings and the 15 picks (validated on creation)."""

    ratings: Mapping[str, int]
    picks: tuple[Pick, ...]
    weights: Mapping[str, int] = field(init=False)
    wwl: float = field(init=False)
    raw_tlx: float = field(init=False)

    def __post_init__(self) -> None:
        unknown = set(self.ratings) - set(KEYS)
        if unknown:
            raise TlxError(f"unknown subscale(s) {', '.join(sorted(unknown))}; subscales: "
                           f"{', '.join(KEYS)}")
        missing = [k for k in KEYS if k not in self.ratings]
        if missing:
            raise TlxError(f"ratings missing for: {', '.join(missing)}")
        ratings = {k: check_rating(k, self.ratings[k]) for k in KEYS}
        picks = tuple(check_picks(self.picks))
        weights = weights_from_picks(picks)
        assert sum(weights.values()) == N_PAIRS
        object.__setattr__(self, "ratings", ratings)
        object.__setattr__(self, "picks", picks)
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "wwl", weighted_workload(ratings, weights))
        object.__setattr__(self, "raw_tlx", raw_tlx(ratings))

    def to_dict(self) -> dict:
        return {"form_version": FORM_VERSION, "ratings": dict(self.ratings),
                "picks": [p.to_dict() for p in self.picks], "weights": dict(self.weights),
                "wwl": self.wwl, "raw_tlx": self.raw_tlx}

    @classmethod
    def from_parts(cls, ratings: Mapping[str, int], picks_data: Iterable[Mapping]) -> "TlxForm":
        return cls(dict(ratings), tuple(Pick.from_dict(d) for d in picks_data))

    def pick_for(self, a: str, b: str) -> Optional[str]:
        key = frozenset((a, b))
        for p in self.picks:
            if p.pair == key:
                return p.chosen
        return None

    def with_rating(self, key: str, value: int) -> "TlxForm":
        if key not in BY_KEY:
            raise TlxError(f"{key!r} is not a subscale ({', '.join(KEYS)})")
        r = dict(self.ratings)
        r[key] = value
        return TlxForm(r, self.picks)

    def with_pick(self, order: int, chosen: str) -> "TlxForm":
        picks = list(self.picks)
        for i, p in enumerate(picks):
            if p.order == order:
                picks[i] = Pick(p.order, p.left, p.right, chosen)
                return TlxForm(dict(self.ratings), tuple(picks))
        raise TlxError(f"there is no pick {order} (picks are numbered 1 to 15)")

    def summary_lines(self) -> list[str]:
        lines = [f"  {'subscale':<16} rating  weight"]
        for s in SUBSCALES:
            lines.append(f"  {s.name:<16} {self.ratings[s.key]:>6}  {self.weights[s.key]:>6}")
        lines.append(f"  weighted workload (WWL) {self.wwl:.2f}   raw TLX {self.raw_tlx:.2f}")
        return lines


def compare_forms(a: TlxForm, b: TlxForm) -> list[str]:
    """Differences between two entries of the same paper form, one readable line each (empty when
    they agree). Ratings and the pick for each pair are compared; so are the order and sides a
    pair was printed in, since those are transcribed from the same sheet."""
    out = []
    for k in KEYS:
        if a.ratings[k] != b.ratings[k]:
            out.append(f"{k}: entry 1 = {a.ratings[k]}, entry 2 = {b.ratings[k]} (correct "
                       f"the wrong one with field={k})")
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
