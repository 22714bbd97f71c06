"""Participant IDs and metadata, validated against the protocol's field definitions.

An ID is a pseudonym matching the protocol's ``participant_id_pattern`` (letters then digits by
default, such as ``P01``): a name does not match it. Metadata holds only the fields the protocol
defines, each one of its allowed values; anything else (a ``name`` key, say) is refused.
"""
from __future__ import annotations

import re
import sys
from typing import Any, Callable, Iterable, Mapping, Optional, TextIO

from study.errors import UserError
from study.protocol.schema import DEFAULT_ID_PATTERN, ParticipantField

#: Characters an ID may ever contain (the database checks this too).
ID_CHARSET = re.compile(r"^[A-Za-z0-9_-]{1,32}$")


def check_participant_id(pid: Any, pattern: str = DEFAULT_ID_PATTERN) -> str:
    if not isinstance(pid, str) or not ID_CHARSET.match(pid) or not re.fullmatch(pattern, pid):
        raise UserError(f"participant={pid!r} is not a valid pseudonymous ID: it must match "
                        f"{pattern} (for example P01); never use a name")
    return pid


#: Who entered a form, made a correction or imported: initials or a short name, never a
#: formula (a leading =, +, - or @ would run in a spreadsheet).
WHO_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 ._'-]{0,63}$")


def is_who(value: Any) -> bool:
    """Whether ``value`` is an acceptable name of who did something (:data:`WHO_PATTERN`)."""
    return isinstance(value, str) and bool(WHO_PATTERN.match(value))


WHO_ALLOWED = ("initials or a short name: letters, digits, spaces and . _ ' -, starting with a "
               "letter or digit, at most 64 characters")


def check_metadata(fields: Iterable[ParticipantField], metadata: Mapping[str, Any], *,
                   synthetic: bool = False) -> dict[str, str]:
    """Return the metadata as ``{field: value}``; raise :class:`UserError` naming the field."""
    fields = list(fields)
    by_name = {f.name: f for f in fields}
    out: dict[str, str] = {}
    for key, value in metadata.items():
        if key not in by_name:
            allowed = ", ".join(by_name) or "none"
            raise UserError(f"participant field {key!r} is not defined by the protocol "
                            f"(fields: {allowed}); the harness records nothing else")
        f = by_name[key]
        if value is None:
            continue
        value = str(value)
        if value not in f.allowed:
            raise UserError(f"{key}={value!r} is not allowed: one of {', '.join(f.allowed)}")
        out[key] = value
    if not synthetic:
        missing = [f.name for f in fields if f.required and f.name not in out]
        if missing:
            raise UserError(f"participant field(s) missing: {', '.join(missing)}")
    return out


def fields_to_data(fields: Iterable[ParticipantField]) -> list[dict]:
    """Field definitions as plain data (stored with the participant, to validate corrections)."""
    return [{"name": f.name, "prompt": f.prompt, "allowed": list(f.allowed),
             "required": bool(f.required)} for f in fields]


def fields_from_data(data: Iterable[Mapping]) -> list[ParticipantField]:
    return [ParticipantField(name=d["name"], prompt=d.get("prompt", ""),
                             allowed=list(d["allowed"]), required=bool(d.get("required", True)))
            for d in data]


def ask_metadata(fields: Iterable[ParticipantField], ask: Callable[[str], str] = input,
                 out: Optional[TextIO] = None) -> Optional[dict[str, str]]:
    """Ask the experimenter each field (a number from the list, or the value itself); a bad
    answer is asked again with the reason; an empty answer skips an optional field. Returns None
    at end of input (nothing is recorded)."""
    out = out or sys.stdout
    meta: dict[str, str] = {}
    try:
        for f in fields:
            options = "  ".join(f"{i}) {v}" for i, v in enumerate(f.allowed, start=1))
            out.write(f"{f.prompt or f.name}:  {options}\n")
            while True:
                answer = ask(f"  {f.name}{'' if f.required else ' (optional)'}: ").strip()
                if not answer and not f.required:
                    break
                if answer.isdigit() and 1 <= int(answer) <= len(f.allowed):
                    meta[f.name] = f.allowed[int(answer) - 1]
                    break
                if answer in f.allowed:
                    meta[f.name] = answer
                    break
                why = "empty entry" if not answer else f"{answer!r} is not allowed"
                out.write(f"  not accepted: {why}: type 1-{len(f.allowed)} or one of "
                          f"{', '.join(f.allowed)}\n")
    except (EOFError, KeyboardInterrupt):
        out.write("\nEnd of input: nothing was recorded.\n")
        return None
    return meta


def ask_consent(ask: Callable[[str], str] = input, out: Optional[TextIO] = None) -> bool:
    """The experimenter confirms that informed consent was obtained, before anything else is
    asked. Only the whole word ``yes`` confirms; ``no``, an empty answer or end of input refuse;
    anything else (``y``, say) is asked again."""
    out = out or sys.stdout
    while True:
        try:
            answer = ask("Has the participant given informed consent for this study? Type yes "
                         "to confirm, no to stop: ").strip().lower()
        except (EOFError, KeyboardInterrupt):
            answer = ""
        if answer == "yes":
            return True
        if answer in ("no", ""):
            out.write("Consent not confirmed: nothing is recorded and the session does not "
                      "start.\n")
            return False
        out.write(f"  not understood: {answer!r}; type the whole word yes to confirm, or no\n")


def enrol(store, participant: str, *, index: int, protocol, synthetic: bool,
          metadata: Mapping[str, str], consent_confirmed: bool,
          ask: Callable[[str], str] = input, out: Optional[TextIO] = None,
          ensure_prompt_possible: Callable[[], None] = lambda: None):
    """Enrol a participant in the study: for a person, informed consent first (nothing is asked
    or stored before it), then the protocol's participant fields not given, then the record.

    Parameters
    ----------
    store : study.storage.StudyStore
        The study (its ``enroll_participant`` stores the participant).
    participant : str
        The pseudonymous ID.
    index : int
        The counterbalancing index.
    protocol : ProtocolConfig
        Its ``participant_fields`` and ``participant_id_pattern``.
    synthetic : bool
        A synthetic participant: no consent, no questions.
    metadata : mapping
        Fields given on the command line (``metadata.FIELD=VALUE``).
    consent_confirmed : bool
        The experimenter confirmed consent on the command line (``consent=confirmed``).
    ask, out
        The experimenter's prompt and where it writes.
    ensure_prompt_possible : callable
        Called before the first question; raises where nobody can answer.

    Returns
    -------
    study.storage.records.Participant

    Raises
    ------
    UserError
        Consent not confirmed, or the fields not completed (nothing recorded).
    """
    fields = list(protocol.participant_fields)
    if synthetic:
        return store.enroll_participant(participant, synthetic=True, metadata=dict(metadata),
                                        fields=fields, participant_index=index,
                                        id_pattern=protocol.participant_id_pattern)
    given = dict(metadata)
    missing = [f for f in fields if f.name not in given]
    if missing or not consent_confirmed:
        ensure_prompt_possible()
    if consent_confirmed:
        consent = "command_line"
    else:
        if not ask_consent(ask, out):
            raise UserError(f"informed consent was not confirmed for {participant}; nothing "
                            f"was asked or recorded")
        consent = "prompt"
    if missing:
        answers = ask_metadata(missing, ask, out)
        if answers is None:
            raise UserError(f"the participant fields of {participant} were not completed; "
                            f"nothing was recorded")
        given.update(answers)
    return store.enroll_participant(participant, synthetic=False, metadata=given,
                                    fields=fields, consent=consent, participant_index=index,
                                    id_pattern=protocol.participant_id_pattern)
