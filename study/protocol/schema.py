"""The protocol schema: the structured config behind ``protocols/protocol/*.yaml``.

A protocol is a sequence of blocks; a block has a phase (``familiarisation`` or ``test``), a
condition, a number of trials, whether a NASA-TLX form follows it, and an optional rest break
after it. The conditions are counterbalanced across participants (see :mod:`study.protocol.plan`):
the blocks are written for participant index 0, and other participants get the conditions
permuted by a row of a balanced Latin square (AB/BA for two conditions). Within a phase, blocks of
different conditions get the same peg pairs and operator seeds, shuffled; ``trial_seeds:
per_condition`` keeps the peg pairs and gives each block its own operator seeds.

Participant metadata fields are defined here too (name, question, allowed values): the harness
records only these, validated, under a pseudonymous ID; never a name.

Hydra rejects unknown keys and wrong types when composing; ``ProtocolConfig.__post_init__``
rejects bad values with one line naming the key (``protocol.blocks[2].condition=...``).
"""
from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import asdict, dataclass, field
from typing import Optional

from omegaconf import MISSING

from contracts.conditions import CONDITIONS, PHASES
from contracts.errors import ConfigError, require, require_finite_range
from contracts.instructions import InstructionsConfig, LegendLabels  # noqa: F401 (re-exported)
from contracts.text import DESCRIPTION_MAX, NAME_MAX, PROMPT_MAX, VALUE_MAX, check_text
from contracts.tlx_form import (DEFAULT_TLX_WHERE, RECORDS, RESOLUTIONS, TLX_WHERE, WEIGHTINGS,
                                TlxFormSpec)

COUNTERBALANCE: tuple[str, ...] = ("latin_square", "none")
#: The longest rest break a protocol may ask for, s (one hour).
MAX_REST_S = 3600.0
#: The most trials a block may have.
MAX_BLOCK_TRIALS = 1000
#: The most pegs on each side of the board.
MAX_PEGS = 16
#: How a phase's conditions share operator noise seeds (see ``trial_seeds``).
TRIAL_SEEDS: tuple[str, ...] = ("shared", "per_condition")

#: Field names that would record who a person is; a protocol may not define them.
FORBIDDEN_FIELDS = frozenset({"name", "first_name", "last_name", "surname", "full_name",
                              "given_name", "family_name", "email", "e_mail", "phone",
                              "address", "date_of_birth", "birth_date", "dob"})

#: A pseudonym: one to three letters, then digits (P01, S12, SUB-7); a name with a number
#: (JaneDoe1) does not match.
DEFAULT_ID_PATTERN = r"^[A-Za-z]{1,3}[-_]?[0-9]{1,6}$"


@dataclass
class ParticipantField:
    """A metadata field recorded for each participant (one of ``allowed``)."""

    #: Lower-case letters, digits and '_', starting with a letter, at most 64 characters.
    name: str = MISSING
    #: The question shown to the experimenter (at most 200 characters, no control characters).
    prompt: str = ""
    #: The values a participant's field may take (each at most 64 characters, no control
    #: characters).
    allowed: list[str] = MISSING
    #: Required for people; synthetic participants may leave any field out.
    required: bool = True


@dataclass
class BlockConfig:
    phase: str = MISSING
    condition: str = MISSING
    #: Trials in the block, 1..1000.
    trials: int = MISSING
    #: A NASA-TLX form follows the block.
    tlx: bool = False
    #: Rest break after the block, s: a finite number in [0, 3600] (0: none).
    rest_after_s: float = 0.0


@dataclass
class TlxFormConfig:
    """The NASA-TLX form the study uses (:mod:`contracts.tlx_form`); the defaults are the
    paper-and-pencil manual's."""

    #: ``step5`` (0-100 in steps of 5, the 21-mark paper scale), ``step1`` or ``continuous``.
    resolution: str = "step5"
    #: ``weighted`` (the 15 pairwise comparisons, WWL) or ``raw`` (raw TLX, no comparisons).
    weighting: str = "weighted"
    #: ``scales`` (the six ratings) or ``score`` (only each block's WWL or raw TLX).
    record: str = "scales"
    #: Where a person fills in the form: ``participant_screen`` (the station's window, by
    #: keyboard, mouse or gamepad; the default) or ``experimenter_prompt`` (the experimenter
    #: types the answers at the terminal). Either stores the same form; a synthetic participant's
    #: comes from the response model.
    where: str = DEFAULT_TLX_WHERE

    def __post_init__(self) -> None:
        for key, allowed in (("resolution", RESOLUTIONS), ("weighting", WEIGHTINGS),
                             ("record", RECORDS), ("where", TLX_WHERE)):
            require(getattr(self, key) in allowed, f"protocol.tlx.{key}", getattr(self, key),
                    f"allowed: {', '.join(allowed)}")

    def spec(self) -> TlxFormSpec:
        """The declared form."""
        return TlxFormSpec(self.resolution, self.weighting, self.record)


@dataclass
class ProtocolConfig:
    """A protocol (``protocols/protocol/<name>.yaml``)."""

    #: Letters, digits, '_', '.', '-', at most 64 characters.
    name: str = MISSING
    #: Free text, at most 1000 characters (tabs and line breaks allowed, no other control
    #: characters).
    description: str = ""
    #: The blocks in order, as participant index 0 does them.
    blocks: list[BlockConfig] = MISSING
    #: ``latin_square``: condition order counterbalanced by participant index (AB/BA for two
    #: conditions, a balanced Latin square for more); ``none``: every participant as written.
    counterbalance: str = "latin_square"
    #: Within a phase, every condition gets the same peg pairs and seeds (shuffled).
    same_trials_across_conditions: bool = True
    #: With same_trials_across_conditions: ``shared`` (the same operator noise seeds too) or
    #: ``per_condition`` (the same peg pairs, each block its own operator noise seeds: what a
    #: placebo against unassisted needs, which with shared seeds differ only by learning).
    trial_seeds: str = "shared"
    #: Pegs on each side of the board (peg indices are 0 .. n-1), 1..16 each; must match the
    #: apparatus.
    n_left_pegs: int = 3
    n_right_pegs: int = 3
    #: A rest break between every two blocks, s (added to each block's own rest_after_s): a
    #: finite number in [0, 3600].
    rest_between_blocks_s: float = 0.0
    #: Participant IDs must match this (letters then digits: a pseudonym, never a name).
    participant_id_pattern: str = DEFAULT_ID_PATTERN
    participant_fields: list[ParticipantField] = field(default_factory=list)
    #: The NASA-TLX form: rating resolution, weighted or raw, the six ratings or only a score.
    tlx: TlxFormConfig = field(default_factory=TlxFormConfig)
    #: What the participant's window says (welcome, task, ready, rest, questionnaire, end).
    instructions: InstructionsConfig = field(default_factory=InstructionsConfig)
    #: Show the participant whether the assistance is active (an overlay line). Off by default;
    #: when on, a placebo shows exactly what the real assistance shows.
    show_assistance_state: bool = False

    def __post_init__(self) -> None:
        require(bool(self.name) and re.fullmatch(r"[A-Za-z0-9_.-]+", self.name) is not None
                and len(self.name) <= NAME_MAX, "protocol.name", self.name,
                f"letters, digits, '_', '.', '-' only, at most {NAME_MAX} characters")
        check_text("protocol.description", self.description, DESCRIPTION_MAX, multiline=True)
        require(len(self.blocks) >= 1, "protocol.blocks", list(self.blocks),
                 "needs at least one block")
        for i, b in enumerate(self.blocks):
            key = f"protocol.blocks[{i}]"
            require(b.phase in PHASES, f"{key}.phase", b.phase, f"allowed: {', '.join(PHASES)}")
            require(b.condition in CONDITIONS, f"{key}.condition", b.condition,
                     f"allowed: {', '.join(CONDITIONS)}")
            require(1 <= b.trials <= MAX_BLOCK_TRIALS, f"{key}.trials", b.trials,
                    f"must be 1..{MAX_BLOCK_TRIALS}")
            require_finite_range(f"{key}.rest_after_s", b.rest_after_s, 0, MAX_REST_S, unit="s")
        require(self.counterbalance in COUNTERBALANCE, "protocol.counterbalance",
                 self.counterbalance, f"allowed: {', '.join(COUNTERBALANCE)}")
        require(self.trial_seeds in TRIAL_SEEDS, "protocol.trial_seeds", self.trial_seeds,
                f"allowed: {', '.join(TRIAL_SEEDS)}")
        require(self.trial_seeds == "shared" or self.same_trials_across_conditions,
                "protocol.trial_seeds", self.trial_seeds,
                "per_condition needs same_trials_across_conditions=true (otherwise every block "
                "draws its own peg pairs and seeds)")
        for key in ("n_left_pegs", "n_right_pegs"):
            n = getattr(self, key)
            require(1 <= n <= MAX_PEGS, f"protocol.{key}", n, f"must be 1..{MAX_PEGS}")
        require_finite_range("protocol.rest_between_blocks_s", self.rest_between_blocks_s, 0,
                             MAX_REST_S, unit="s")
        try:
            re.compile(self.participant_id_pattern)
        except re.error as exc:
            raise ConfigError(f"protocol.participant_id_pattern={self.participant_id_pattern!r} "
                              f"is invalid: not a regular expression ({exc})") from None
        names = set()
        for i, f in enumerate(self.participant_fields):
            key = f"protocol.participant_fields[{i}]"
            require(re.fullmatch(r"[a-z][a-z0-9_]{0,63}", f.name or "") is not None,
                    f"{key}.name", f.name, "lower-case letters, digits and '_', starting with a "
                    "letter, at most 64 characters")
            require(f.name not in FORBIDDEN_FIELDS, f"{key}.name", f.name,
                     "the harness never records who a participant is (no names or contacts)")
            require(f.name not in names, f"{key}.name", f.name, "defined twice")
            names.add(f.name)
            check_text(f"{key}.prompt", f.prompt, PROMPT_MAX)
            require(len(f.allowed) >= 1 and len(set(f.allowed)) == len(f.allowed),
                     f"{key}.allowed", list(f.allowed), "needs at least one value, no repeats")
            for j, value in enumerate(f.allowed):
                check_text(f"{key}.allowed[{j}]", value, VALUE_MAX)
        if self.same_trials_across_conditions:
            for phase in PHASES:
                counts = {(b.condition, b.trials) for b in self.blocks if b.phase == phase}
                conds = {c for c, _ in counts}
                if len(conds) > 1 and len({n for _, n in counts}) > 1:
                    raise ConfigError(
                        f"protocol.blocks: in the {phase} phase the conditions have different "
                        f"trial counts ({', '.join(f'{c}={n}' for c, n in sorted(counts))}); "
                        "with same_trials_across_conditions=true they must be equal")

    # -- helpers -------------------------------------------------------------------------------
    def conditions(self) -> list[str]:
        """The distinct conditions, in order of first appearance."""
        out: list[str] = []
        for b in self.blocks:
            if b.condition not in out:
                out.append(b.condition)
        return out

    def get_field(self, name: str) -> Optional[ParticipantField]:
        for f in self.participant_fields:
            if f.name == name:
                return f
        return None


def register(cs) -> None:
    cs.store(group="protocol", name="base_protocol", node=ProtocolConfig)


def with_schema_defaults(stored: dict) -> dict:
    """A protocol as a session stored it, with the schema's defaults for the keys it predates
    (``tlx``, ``trial_seeds``, ...): a study begun before a key existed keeps its meaning.

    Parameters
    ----------
    stored : dict
        The protocol of a session's stored config (plain JSON).

    Returns
    -------
    dict
        ``stored`` with every schema field it lacks at its default, as JSON.
    """
    out = dict(stored)
    for f in dataclasses.fields(ProtocolConfig):
        if f.default is not dataclasses.MISSING:
            value = f.default
        elif f.default_factory is not dataclasses.MISSING:
            value = f.default_factory()
        else:
            continue
        if value == MISSING:   # a required key has no default to assume
            continue
        if f.name in out:
            if dataclasses.is_dataclass(value) and isinstance(out[f.name], dict):
                # a section the session stored before one of its keys existed (tlx.where)
                default = json.loads(json.dumps(asdict(value), default=str))
                out[f.name] = {**default, **out[f.name]}
            continue
        value = asdict(value) if dataclasses.is_dataclass(value) else value
        out[f.name] = json.loads(json.dumps(value, default=str))
    return out
