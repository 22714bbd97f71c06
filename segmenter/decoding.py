"""From per-frame predictions to the online segment: raw argmax, or decoding with the task order.

A per-frame classifier flickers near boundaries and sometimes names a segment that cannot follow
the current one. The task's order is known: the vocabulary lists the segments in order, and a drop
returns to the reach segment of the current half (for the seed task ids 1..4 return to 0 and 6..8
to 5; ``drop_returns_to``). Three modes, all causal (frame t uses frames up to t only):

``argmax``
    the method's per-frame prediction, unchanged (the seed's reading).
``task_order`` (default)
    a left-to-right hidden Markov filter. From segment s the task may stay, move forward to
    s + 1 .. s + ``max_skip``, or drop back to ``drop_returns_to[s]``; no other move has any
    probability. Transition probabilities are counted from the TRAINING label sequences (plus one
    pseudo-count per allowed move); the emission model P(prediction | segment) is the method's
    confusion matrix on the training frames (plus one pseudo-count), mixed with
    ``emission_floor`` of uniform because in-sample confusion is optimistic. For clustering
    methods the observation is the cluster (leaf) id rather than its majority label, so
    P(leaf | segment) keeps what a mixed cluster says about the segment. Each frame's segment is
    the argmax of the forward (filtering) posterior, starting at ``start_segment`` (every trial
    starts in reach_left).

    With ``min_duration_fraction`` f > 0 every segment s is a chain of d_s = max(1, floor(f x
    the shortest occurrence of s in the training labels)) states that must be passed in order
    before s can be left (a minimum-duration, semi-Markov approximation); the last state of the
    chain holds the counted stay, forward and drop moves, its stay count less the d_s - 1
    steps the chain takes per occurrence. So no training sequence breaks the constraint (f <=
    1), and the filter can no longer race through several segments in a few frames when the
    observations favour a later one. Why: on one apparatus fold the tool placing the tube on
    the right peg looked to the clusters like the start of the transport back (both hold the
    tube at that peg), and the filter jumped from place_right through return, reach and grasp
    to transport_left in four frames; the posterior of a segment is the sum over its chain,
    so entering a segment is reported at once and a true transition is not delayed.
``persistence``
    a simple rule: move to an allowed segment (forward or drop, as above) once the prediction has
    named it for ``switch_frames`` consecutive frames; ignore any other prediction. Costs a delay of
    ``switch_frames - 1`` frames per transition.

The same :meth:`TaskOrderDecoder.step` runs online and in batch (:func:`decode`), so they agree
exactly; :mod:`segmenter.evaluate` scores every mode side by side, which measures what the task
order is worth.
"""
from __future__ import annotations

import copy
from typing import Optional, Sequence

import numpy as np

from segmenter.metrics import segments_of

MODES = ("task_order", "persistence", "argmax")


def default_drop_returns_to(n_segments: int) -> list[int]:
    """The seed task's rule for 9 segments (0..4 -> 0, 5..8 -> 5); otherwise back to 0."""
    if n_segments == 9:
        return [0 if s < 5 else 5 for s in range(9)]
    return [0] * n_segments


class TaskOrderDecoder:
    """``fit(raw_list, labels_list)`` on training demonstrations, then ``reset()`` and
    ``step(raw) -> (segment, (from, to) or None)`` per frame. Fitted: ``transition_`` (n x n,
    rows sum to 1), ``emission_`` (n x n_raw, P(prediction | segment))."""

    def __init__(self, n_segments: int, mode: str = "task_order", switch_frames: int = 3,
                 max_skip: int = 1, start_segment: int = 0,
                 drop_returns_to: Optional[Sequence[int]] = None,
                 emission_floor: float = 0.05, min_duration_fraction: float = 0.0) -> None:
        if mode not in MODES:
            raise ValueError(f"decoder mode {mode!r}; allowed: {', '.join(MODES)}")
        self.n_segments = int(n_segments)
        self.mode = mode
        self.switch_frames = int(switch_frames)
        self.max_skip = int(max_skip)
        self.start_segment = int(start_segment)
        drop = list(drop_returns_to) if drop_returns_to is not None else \
            default_drop_returns_to(self.n_segments)
        if len(drop) != self.n_segments:
            raise ValueError(f"decoder.drop_returns_to has {len(drop)} entries; the vocabulary "
                             f"has {self.n_segments} segments")
        if not 0 <= self.start_segment < self.n_segments:
            raise ValueError(f"decoder.start_segment={self.start_segment} is outside 0.."
                             f"{self.n_segments - 1}")
        self.drop_returns_to = drop
        self.emission_floor = float(emission_floor)
        if not 0 <= min_duration_fraction <= 1:
            raise ValueError(f"decoder.min_duration_fraction={min_duration_fraction} is outside "
                             f"[0, 1]")
        self.min_duration_fraction = float(min_duration_fraction)
        self._allowed = [self._allowed_from(s) for s in range(self.n_segments)]
        self.reset()

    def _allowed_from(self, s: int) -> frozenset:
        fwd = {j for j in range(s + 1, s + self.max_skip + 1) if j < self.n_segments}
        back = {int(self.drop_returns_to[s])} - {s}
        return frozenset(fwd | back)

    def fit(self, raw_list: Sequence[np.ndarray], labels_list: Sequence[np.ndarray],
            obs_list: Optional[Sequence[np.ndarray]] = None, n_obs: Optional[int] = None
            ) -> "TaskOrderDecoder":
        """Count transitions in the training ``labels_list`` and the emission table of the
        training observations: ``obs_list`` (ids 0..n_obs-1, e.g. cluster leaves) when given,
        else the per-frame predictions ``raw_list``."""
        n = self.n_segments
        mask = np.eye(n, dtype=bool)
        for s in range(n):
            mask[s, list(self._allowed[s])] = True
        counts = mask.astype(float)  # one pseudo-count per allowed move
        self.uses_obs_ = obs_list is not None
        n_sym = int(n_obs) if self.uses_obs_ else n
        conf = np.ones((n, n_sym))
        for i, y in enumerate(labels_list):
            y = np.asarray(y, int)
            o = np.asarray(obs_list[i] if self.uses_obs_ else raw_list[i], int)
            np.add.at(counts, (y[:-1], y[1:]), mask[y[:-1], y[1:]].astype(float))
            ok = (o >= 0) & (o < n_sym)
            np.add.at(conf, (y[ok], o[ok]), 1.0)
        self.transition_ = counts / counts.sum(axis=1, keepdims=True)
        conf /= conf.sum(axis=1, keepdims=True)
        self.emission_ = (1 - self.emission_floor) * conf + self.emission_floor / n_sym
        self.n_obs_ = n_sym
        self._fit_chains(labels_list, counts)
        self.reset()
        return self

    def _fit_chains(self, labels_list: Sequence[np.ndarray], counts: np.ndarray) -> None:
        """``min_duration_`` (d_s per segment), and the chain-expanded transition matrix
        ``chain_transition_`` with ``chain_segment_`` (the segment of each chain state); where
        every d_s is 1 the chain is the segment HMM itself and none is built."""
        n = self.n_segments
        runs: list[list[int]] = [[] for _ in range(n)]
        for y in labels_list:
            for label, a, b in zip(*segments_of(np.asarray(y, int))):
                runs[label].append(int(b - a))
        f = self.min_duration_fraction
        d = [max(1, int(np.floor(f * min(r)))) if r else 1 for r in runs]
        self.min_duration_ = d
        self.chain_transition_ = self.chain_segment_ = self.chain_start_ = None
        if max(d) == 1:
            return
        start = np.r_[0, np.cumsum(d)].astype(int)
        stay = counts.copy()
        for s in range(n):  # the chain takes d_s - 1 of each occurrence's stays
            stay[s, s] = max(1.0, stay[s, s] - (d[s] - 1) * len(runs[s]))
        p = stay / stay.sum(axis=1, keepdims=True)
        t = np.zeros((start[-1], start[-1]))
        for s in range(n):
            for i in range(d[s] - 1):
                t[start[s] + i, start[s] + i + 1] = 1.0
            last = start[s + 1] - 1
            for j in np.flatnonzero(p[s]):
                t[last, last if j == s else start[j]] += p[s, j]
        self.chain_transition_ = t
        self.chain_segment_ = np.repeat(np.arange(n), d)
        self.chain_start_ = start[:-1]

    def with_mode(self, mode: str) -> "TaskOrderDecoder":
        """A copy (sharing the fitted tables) decoding with another mode."""
        if mode not in MODES:
            raise ValueError(f"decoder mode {mode!r}; allowed: {', '.join(MODES)}")
        other = copy.copy(self)
        other.mode = mode
        other.reset()
        return other

    def reset(self) -> None:
        self.current: Optional[int] = None if self.mode == "argmax" else self.start_segment
        self._candidate: Optional[int] = None
        self._count = 0
        self._alpha: Optional[np.ndarray] = None

    def step(self, raw: int, obs: Optional[int] = None) -> tuple[int, Optional[tuple[int, int]]]:
        """One frame: ``raw`` the method's per-frame segment, ``obs`` its observation symbol
        (cluster leaf) where the decoder was fitted with observations."""
        raw = int(raw)
        prev = self.current
        if self.mode == "argmax":
            self.current = raw
        elif self.mode == "persistence":
            self._persist(raw)
        else:
            if getattr(self, "uses_obs_", False):
                if obs is None:
                    raise ValueError("this decoder was fitted on cluster observations; pass obs")
                self._filter(int(obs))
            else:
                self._filter(raw)
        cur = self.current
        return cur, ((prev, cur) if prev is not None and prev != cur else None)

    def _persist(self, raw: int) -> None:
        prev = self.current
        if raw == prev:
            self._candidate, self._count = None, 0
        elif raw in self._allowed[prev]:
            if raw == self._candidate:
                self._count += 1
            else:
                self._candidate, self._count = raw, 1
            if self._count >= self.switch_frames:
                self.current = raw
                self._candidate, self._count = None, 0
        else:
            self._candidate, self._count = None, 0

    def _filter(self, raw: int) -> None:
        if not hasattr(self, "emission_"):
            raise ValueError("the task_order decoder is not fitted (fit it on training "
                             "predictions and labels)")
        e = self.emission_[:, raw] if 0 <= raw < self.n_obs_ else np.ones(self.n_segments)
        chain = getattr(self, "chain_transition_", None)  # None: fitted before chains existed
        if chain is None:
            transition, start, segment_of = self.transition_, self.start_segment, None
        else:
            transition, segment_of = chain, self.chain_segment_
            start, e = self.chain_start_[self.start_segment], e[segment_of]
        if self._alpha is None:
            a = np.zeros(len(transition))
            a[start] = 1.0
        else:
            a = self._alpha @ transition
        a = a * e
        total = a.sum()
        self._alpha = a / total if total > 0 else np.full(len(a), 1 / len(a))
        posterior = self._alpha if segment_of is None else \
            np.bincount(segment_of, self._alpha, self.n_segments)
        self.current = int(np.argmax(posterior))


def decode(raw: np.ndarray, decoder: TaskOrderDecoder, obs: Optional[np.ndarray] = None
           ) -> np.ndarray:
    """Decode one demonstration's per-frame predictions (resets the decoder first)."""
    decoder.reset()
    raw = np.asarray(raw)
    if obs is None:
        return np.array([decoder.step(r)[0] for r in raw], dtype=np.int64)
    return np.array([decoder.step(r, o)[0] for r, o in zip(raw, np.asarray(obs))],
                    dtype=np.int64)


def decoder_from_config(dc, n_segments: int) -> TaskOrderDecoder:
    return TaskOrderDecoder(n_segments, mode=dc.mode, switch_frames=dc.switch_frames,
                            max_skip=dc.max_skip, start_segment=dc.start_segment,
                            drop_returns_to=dc.drop_returns_to,
                            emission_floor=dc.emission_floor,
                            min_duration_fraction=dc.min_duration_fraction)
