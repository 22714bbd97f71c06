"""A participant's session plan, derived from the protocol, the participant index and a seeded
Generator; stored (as plain JSON data) in the sessions table before the first trial.

Counterbalancing: the protocol's blocks are written as participant index 0 does them. The distinct
conditions, in order of first appearance, are permuted for participant ``i`` by row ``i`` of a
balanced Latin square (Williams design): for two conditions AB for even indices and BA for odd
ones; for ``n`` conditions, ``n`` rows when ``n`` is even and ``2n`` rows (each row and its reverse)
when it is odd, so each condition precedes each other equally often. The order is applied within
each phase to that phase's own conditions (:func:`phase_mappings`): a familiarisation written as
unassisted only stays unassisted for every participant, while the seed's familiarisation, which
has both conditions, follows the participant's order like its test blocks.

Trials: within a phase every condition gets the same set of (peg_from, peg_to, seed), shuffled
independently per block, so conditions differ only in the assistance. ``peg_from`` is the index
of a left peg, ``peg_to`` of a right peg. Pairs are drawn without replacement from all
``n_left x n_right`` pairs (whole cycles first when a block has more trials than pairs).
``seed`` seeds the operator's noise for that trial; an aborted trial is run again with the same
seed. With ``trial_seeds: per_condition`` the peg pairs and their order are the same as with
``shared``, and every block then draws its own seeds (after all other draws), so two conditions
differ in the assistance and in independent operator noise (with shared seeds a placebo trial
and the unassisted trial of its pegs share the operator's noise, and differ only by learning).
Every draw comes from the Generator passed in, in a fixed order: the plan is a pure function of
(protocol, participant index, Generator state).

Plan format (``plan_version`` 1)::

    {"plan_version": 1, "protocol": "seed", "participant": "P01", "participant_index": 0,
     "study_seed": 0, "condition_order": ["unassisted", "assisted"], "n_trials": 12,
     "blocks": [{"block": 1, "phase": "familiarisation", "condition": "unassisted",
                 "tlx": false, "rest_after_s": 0.0,
                 "trials": [{"trial": 1, "seq": 1, "peg_from": 2, "peg_to": 0,
                             "seed": 123456789}, ...]}, ...]}

Blocks and trials are numbered from 1, in the order the participant does them; ``seq`` counts
trials across the session.
"""
from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from study.protocol.schema import CONDITIONS, PHASES, ProtocolConfig

PLAN_VERSION = 1
SEED_HIGH = 2**31 - 1


def williams_rows(n: int) -> list[list[int]]:
    """Rows of a balanced Latin square for ``n`` conditions (``n`` rows if even, ``2n`` if odd)."""
    if n < 1:
        raise ValueError("need at least one condition")
    first = [0]
    lo, hi = 1, n - 1
    take_lo = True
    while len(first) < n:
        if take_lo:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
        take_lo = not take_lo
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2 == 1 and n > 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


def condition_order(conditions: list[str], participant_index: int,
                    counterbalance: str = "latin_square") -> list[str]:
    """The order in which participant ``participant_index`` does ``conditions``."""
    if participant_index < 0:
        raise ValueError(f"participant_index={participant_index} must be >= 0")
    if counterbalance == "none" or len(conditions) <= 1:
        return list(conditions)
    rows = williams_rows(len(conditions))
    row = rows[participant_index % len(rows)]
    return [conditions[i] for i in row]


def phase_mappings(protocol: ProtocolConfig, order: list[str]) -> dict[str, dict[str, str]]:
    """For each phase, which written condition each of its blocks gets for this participant.

    Counterbalancing reorders the conditions *within* a phase: a phase's blocks take that phase's
    own conditions in the participant's order, so a phase keeps the conditions its blocks state
    (a familiarisation written as unassisted only stays unassisted). A phase holding every
    condition gets the participant's whole order.

    Parameters
    ----------
    protocol : ProtocolConfig
    order : list of str
        The participant's order of all the protocol's conditions (:func:`condition_order`).

    Returns
    -------
    dict
        ``{phase: {written condition: condition run}}``.
    """
    out: dict[str, dict[str, str]] = {}
    for phase in PHASES:
        written = list(dict.fromkeys(b.condition for b in protocol.blocks if b.phase == phase))
        if written:
            out[phase] = dict(zip(written, [c for c in order if c in written]))
    return out


def plan_rng(study_seed: int, participant_index: int) -> np.random.Generator:
    """The Generator a participant's plan is drawn from (study seed, participant index)."""
    return np.random.default_rng([int(study_seed), int(participant_index)])


def _draw_trial_set(n: int, n_left: int, n_right: int, rng: np.random.Generator) -> list[dict]:
    pairs = [(a, b) for a in range(n_left) for b in range(n_right)]
    chosen: list[tuple[int, int]] = []
    while len(chosen) < n:
        k = min(len(pairs), n - len(chosen))
        idx = rng.permutation(len(pairs))[:k]
        chosen += [pairs[int(i)] for i in idx]
    seeds = rng.integers(0, SEED_HIGH, size=n)
    return [{"peg_from": a, "peg_to": b, "seed": int(s)} for (a, b), s in zip(chosen, seeds)]


def make_plan(protocol: ProtocolConfig, participant_index: int, rng: np.random.Generator, *,
              participant: Optional[str] = None, study_seed: Optional[int] = None) -> dict:
    """Derive the session plan (plain JSON-able data; see the module docstring)."""
    written = protocol.conditions()
    order = condition_order(written, participant_index, protocol.counterbalance)
    mappings = phase_mappings(protocol, order)

    # Trial sets: one per phase (shared by its blocks), or one per block.
    block_sets: list[list[dict]] = [[] for _ in protocol.blocks]
    phases = [p for p in PHASES if any(b.phase == p for b in protocol.blocks)]
    for phase in phases:
        idx = [i for i, b in enumerate(protocol.blocks) if b.phase == phase]
        if protocol.same_trials_across_conditions:
            n = max(protocol.blocks[i].trials for i in idx)
            base = _draw_trial_set(n, protocol.n_left_pegs, protocol.n_right_pegs, rng)
            for i in idx:
                perm = rng.permutation(n)[: protocol.blocks[i].trials]
                block_sets[i] = [dict(base[int(j)]) for j in perm]
        else:
            for i in idx:
                block_sets[i] = _draw_trial_set(protocol.blocks[i].trials, protocol.n_left_pegs,
                                                protocol.n_right_pegs, rng)
    if protocol.same_trials_across_conditions and protocol.trial_seeds == "per_condition":
        for trials in block_sets:   # last, so the peg pairs and their order stay as with shared
            for spec, seed in zip(trials, rng.integers(0, SEED_HIGH, size=len(trials))):
                spec["seed"] = int(seed)

    blocks = []
    seq = 0
    last = len(protocol.blocks) - 1
    for i, b in enumerate(protocol.blocks):
        trials = []
        for t, spec in enumerate(block_sets[i], start=1):
            seq += 1
            trials.append({"trial": t, "seq": seq, **spec})
        rest = float(b.rest_after_s) + (float(protocol.rest_between_blocks_s) if i < last else 0.0)
        blocks.append({"block": i + 1, "phase": b.phase,
                       "condition": mappings[b.phase][b.condition],
                       "tlx": bool(b.tlx), "rest_after_s": rest, "trials": trials})
    plan = {"plan_version": PLAN_VERSION, "protocol": protocol.name, "participant": participant,
            "participant_index": int(participant_index), "study_seed": study_seed,
            "condition_order": order, "n_trials": seq, "blocks": blocks}
    validate_plan(plan)
    return plan


def validate_plan(plan: Any) -> None:
    """Check a plan's structure (the store refuses a session whose plan does not pass)."""

    def fail(msg: str) -> None:
        raise ValueError(f"invalid session plan: {msg}")

    if not isinstance(plan, dict):
        fail("not a mapping")
    if plan.get("plan_version") != PLAN_VERSION:
        fail(f"plan_version {plan.get('plan_version')!r}; this harness reads {PLAN_VERSION}")
    blocks = plan.get("blocks")
    if not isinstance(blocks, list) or not blocks:
        fail("no blocks")
    seq = 0
    for i, b in enumerate(blocks, start=1):
        if b.get("block") != i:
            fail(f"block {i} is numbered {b.get('block')!r}")
        if b.get("phase") not in PHASES:
            fail(f"block {i}: phase {b.get('phase')!r}")
        if b.get("condition") not in CONDITIONS:
            fail(f"block {i}: condition {b.get('condition')!r}")
        if not isinstance(b.get("tlx"), bool):
            fail(f"block {i}: tlx must be true or false")
        trials = b.get("trials")
        if not isinstance(trials, list) or not trials:
            fail(f"block {i}: no trials")
        for j, t in enumerate(trials, start=1):
            seq += 1
            if t.get("trial") != j or t.get("seq") != seq:
                fail(f"block {i} trial {j}: numbered {t.get('trial')!r} (seq {t.get('seq')!r})")
            for k in ("peg_from", "peg_to", "seed"):
                v = t.get(k)
                if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                    fail(f"block {i} trial {j}: {k}={v!r} must be an integer >= 0")
    if plan.get("n_trials") != seq:
        fail(f"n_trials {plan.get('n_trials')!r} but the blocks hold {seq} trials")


#: What ``study plan`` says the pegs and seeds mean (:func:`plan_lines`).
PLAN_KEY = ("pegs L->R: left peg L to right peg R (numbered 0-2 per side, as peg_from and "
            "peg_to in docs/data-dictionary.md); seed: the trial's operator seed (an aborted "
            "trial runs again with it)")


def plan_lines(plan: dict, *, overridden: Sequence[str] = ()) -> list[str]:
    """The plan as text, for the experimenter (conditions are shown: it is not for the
    participant's eyes, since the placebo condition must stay blind): a header, what the pegs
    and seeds mean, then per block a line and per trial its pegs and operator seed.

    Parameters
    ----------
    plan : dict
        A plan of :func:`make_plan`.
    overridden : sequence of str
        The protocol's fields set on the command line (they differ from the protocol file's
        own), named in the header: ``protocol seed, blocks overridden on the command line``.
    """
    who = plan.get("participant") or f"index {plan['participant_index']}"
    changed = (f", {' and '.join(overridden)} overridden on the command line"
               if overridden else "")
    lines = [f"plan for {who} (protocol {plan['protocol']}{changed}, order "
             f"{' -> '.join(plan['condition_order'])}, {plan['n_trials']} trials)",
             f"  {PLAN_KEY}"]
    for b in plan["blocks"]:
        extra = (", then NASA-TLX" if b["tlx"] else "") + (
            f", rest {b['rest_after_s']:g} s" if b["rest_after_s"] else "")
        lines.append(f"  block {b['block']}: {b['phase']:<15} {b['condition']:<15} "
                     f"{len(b['trials'])} trials{extra}")
        for t in b["trials"]:
            lines.append(f"    trial {t['trial']} (#{t['seq']}): pegs {t['peg_from']}->"
                         f"{t['peg_to']}, seed {t['seed']}")
    return lines
