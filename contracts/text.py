"""Free text a person types (a correction's reason, who entered a form, a protocol's prompts and
allowed values): its length limits, the characters refused on the way in, and how stored text is
shown on a terminal.

Text is checked where it comes in (the config schemas, :func:`check_text`): control characters
(C0 including tab and line breaks, DEL, C1, and so every ANSI/OSC escape sequence, which starts
with ESC or a C1 introducer), the Unicode bidirectional overrides and the line and paragraph
separators are refused in one line, as is text over its length limit. Text already stored (by an
older version, or by an import) is shown through :func:`printable`, which writes each such
character as a visible escape (``\\x1b``, ``\\u202e``), so a record can never move the cursor,
retitle the terminal or hide what follows it.
"""
from __future__ import annotations

import re
from typing import Any

from contracts.errors import ConfigError

#: Length limits of free text, in characters.
REASON_MAX = 500        # why a value is corrected (study correct reason=), a typed trial reason
WHO_MAX = 64            # who did something (by=, entered_by=): initials or a short name
PROMPT_MAX = 200        # a participant field's question (protocol.participant_fields[i].prompt)
VALUE_MAX = 64          # one allowed value of a participant field (so every metadata value)
DESCRIPTION_MAX = 1000  # a protocol's description
NAME_MAX = 64           # a protocol's name

#: Characters never accepted in free text and escaped on display: C0 (tab and line breaks
#: included), DEL, C1, the bidirectional marks, embeddings, overrides and isolates, and the
#: Unicode line and paragraph separators.
CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069"
                     "\u2028\u2029]")


def text_allowed(max_len: int, multiline: bool = False) -> str:
    """What a free-text field allows, as the one-line refusal says it."""
    return (f"text of at most {max_len} characters, without control characters "
            + ("other than tabs and line breaks" if multiline
               else "(no escape sequences, tabs or line breaks)"))


def _escape(match: re.Match) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def printable(text: Any) -> str:
    """``text`` (``str()`` of anything) with every character of :data:`CONTROL` written as a
    visible escape: ESC becomes ``\\x1b``, a line break ``\\x0a``, a right-to-left override
    ``\\u202e``. Everything else is kept as it is, so ordinary text prints unchanged.

    Parameters
    ----------
    text : Any
        Stored free text (or a message that quotes it).

    Returns
    -------
    str
        One line, safe to print on a terminal.
    """
    return CONTROL.sub(_escape, str(text))


def shorten(text: Any, limit: int = 80) -> str:
    """``repr(text)`` cut to about ``limit`` characters with its length, for a message quoting a
    value that may be long."""
    s = str(text)
    if len(s) <= limit:
        return repr(s)
    return f"{s[:limit]!r}... ({len(s)} characters)"


def check_text(key: str, value: Any, max_len: int, *, multiline: bool = False) -> None:
    """Raise :class:`ConfigError` unless ``value`` (None passes) is a string of at most
    ``max_len`` characters without control characters (:data:`CONTROL`).

    Parameters
    ----------
    key : str
        The parameter as a user writes it (``reason``, ``protocol.participant_fields[0].prompt``).
    value : Any
        The text given, or None where the field is optional.
    max_len : int
        The field's length limit (:data:`REASON_MAX`, ...).
    multiline : bool
        Allow tabs and line breaks (``\\t``, ``\\n``; a protocol's description).
    """
    if value is None:
        return
    if not isinstance(value, str):
        raise ConfigError(f"{key}={value!r} is invalid: must be text")
    if len(value) > max_len:
        raise ConfigError(f"{key}={shorten(value)} is invalid: {text_allowed(max_len, multiline)}"
                          f"")
    bad = CONTROL.findall(value.replace("\t", "").replace("\n", "") if multiline else value)
    if bad:
        raise ConfigError(f"{key}={shorten(value)} is invalid: {text_allowed(max_len, multiline)}"
                          f"; found {printable(bad[0])}")
