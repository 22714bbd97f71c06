"""Participant IDs and metadata, validated against the protocol's field definitions.

An ID is a pseudonym matching the protocol's ``participant_id_pattern`` (letters then digits by
default, such as ``P01``): a name does not match it. Metadata holds only the fields the protocol
defines, each one of its allowed values; anything else (a ``name`` key, say) is refused.
"""
from __future__ import annotations

import re
from typing import Any, Iterable, Mapping

from study.errors import UserError
from study.protocol.schema import DEFAULT_ID_PATTERN, ParticipantField

#: Characters an ID may ever contain (the database checks this too).
ID_CHARSET = re.compile(r"^[A-Za-z0-9_-]{1,32}$")


def check_participant_id(pid: Any, pattern: str = DEFAULT_ID_PATTERN) -> str:
    if not isinstance(pid, str) or not ID_CHARSET.match(pid) or not re.fullmatch(pattern, pid):
        raise UserError(f"participant={pid!r} is not a valid pseudonymous ID: it must match "
                        f"{pattern} (for example P01); never use a name")
    return pid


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
