"""The NASA-TLX form on the command line.

:func:`run_form` asks the six ratings, then the 15 pairwise comparisons (random order, random
sides, from the Generator it is given), shows a summary and asks to confirm. It follows the form
the protocol declares (:mod:`contracts.tlx_form`): ratings in steps of 5 (the default), of 1 or
on a continuous line; no comparisons for the raw TLX; for a score-only form, one number, the
block's WWL or raw TLX. A bad entry (empty, text, out of range, off the declared grid, not 1 or
2) is answered with the reason and asked again.
End of input (or Ctrl-C) at any prompt returns ``None``: nothing is saved, since the form object
exists only once it is complete and confirmed. Reading goes through a prompt function (``input``
by default) or a text stream, so tests drive the real loop with real text.
"""
from __future__ import annotations

import sys
from typing import Callable, Optional, TextIO

import numpy as np

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec
from study.tlx.scales import (BY_KEY, KEYS, N_PAIRS, SUBSCALES, Pick, TlxError, TlxForm,
                              check_rating, check_score, presentation)


class _EndOfInput(Exception):
    pass


def stream_prompter(stdin: TextIO, out: TextIO) -> Callable[[str], str]:
    """A prompt function reading lines from ``stdin`` (EOF raises :class:`EOFError`)."""

    def ask(prompt: str) -> str:
        out.write(prompt)
        out.flush()
        line = stdin.readline()
        if line == "":
            raise EOFError
        return line.rstrip("\r\n")

    return ask


def _number(text: str, what: str) -> float:
    s = text.strip()
    if not s:
        raise TlxError(f"empty entry: type the {what}")
    try:
        value = float(s)
    except ValueError:
        raise TlxError(f"{s!r} is not a number: type the {what}") from None
    if not np.isfinite(value):
        raise TlxError(f"{s!r} is not a number: type the {what}")
    return value


def parse_rating(key: str, text: str, spec: TlxFormSpec = DEFAULT_FORM) -> int | float:
    """A typed rating of form ``spec``, or :class:`TlxError` with the reason."""
    name = BY_KEY[key].name
    value = _number(text, f"{name} rating, a number from 0 to 100"
                    + ("" if spec.step is None else f" in steps of {spec.step}"))
    if spec.step is not None and not value.is_integer():
        raise TlxError(f"{text.strip()!r} is not a whole number: ratings are "
                       f"{spec.rating_rule}")
    try:
        return check_rating(key, int(value) if value.is_integer() else value, spec)
    except TlxError as exc:
        raise TlxError(str(exc).split(": ", 1)[1]) from None


def parse_score(text: str, spec: TlxFormSpec) -> float:
    """A typed block score (WWL or raw TLX, 0-100), or :class:`TlxError` with the reason."""
    value = _number(text, f"block's {spec.workload_name}, a number from 0 to 100")
    try:
        return check_score(value, spec)
    except TlxError as exc:
        raise TlxError(str(exc).split(": ", 1)[1]) from None


def parse_pick(text: str, left: str, right: str) -> str:
    s = text.strip().lower()
    if not s:
        raise TlxError("empty entry: type 1 or 2")
    if s == "1":
        return left
    if s == "2":
        return right
    for key in (left, right):
        if s in (key, BY_KEY[key].name.lower()):
            return key
    raise TlxError(f"{text.strip()!r} is not an answer: type 1 for {BY_KEY[left].name} or 2 for "
                   f"{BY_KEY[right].name}")


def run_form(rng: np.random.Generator, *, ask: Optional[Callable[[str], str]] = None,
             stdin: Optional[TextIO] = None, out: Optional[TextIO] = None,
             title: str = "NASA-TLX", spec: TlxFormSpec = DEFAULT_FORM) -> Optional[TlxForm]:
    """Take one NASA-TLX form interactively; return it when confirmed, ``None`` otherwise.

    Parameters
    ----------
    rng : numpy.random.Generator
        The order and sides of the 15 pairs (drawn only by a weighted per-scale form).
    ask : callable, optional
        A prompt function like :func:`input` (raising EOFError at end of input); without it
        lines are read from ``stdin`` (default ``sys.stdin``).
    stdin, out : text streams, optional
        Where answers are read (without ``ask``) and output goes (default ``sys.stdout``).
    title : str
        The form's first line.
    spec : TlxFormSpec
        The form the protocol declares (default: the manual's).

    Returns
    -------
    TlxForm or None
        The confirmed form; None when it was discarded or input ended. It never raises for
        anything typed.
    """
    out = out or sys.stdout
    if ask is None:
        ask = stream_prompter(stdin or sys.stdin, out)

    def say(line: str = "") -> None:
        out.write(line + "\n")
        out.flush()

    def prompt(text: str, parse):
        while True:
            try:
                answer = ask(text)
            except (EOFError, KeyboardInterrupt):
                raise _EndOfInput from None
            try:
                return parse(answer)
            except TlxError as exc:
                say(f"  not accepted: {exc}")

    try:
        say(title)
        if not spec.per_scale:
            return _confirm_score(spec, prompt, say)
        grid = "" if spec.step is None else f" in steps of {spec.step}"
        say(f"Rate each scale from 0 to 100{grid}"
            + (" (decimals allowed)" if spec.step is None else "")
            + ", for the task you just did.")
        ratings: dict[str, int | float] = {}

        def rate(s) -> None:
            say("")
            say(f"{s.name}: {s.question}")
            say(f"  ({s.definition})")
            ratings[s.key] = prompt(f"  {s.name} [0 = {s.low} ... 100 = {s.high}]: ",
                                    lambda t, k=s.key: parse_rating(k, t, spec))

        for s in SUBSCALES:
            rate(s)

        picks = []
        if spec.has_picks:
            say("")
            say(f"Now {N_PAIRS} pairs: each time pick the scale that contributed more to the "
                "workload of this task.")
            for order, (left, right) in enumerate(presentation(rng), start=1):
                say(f"Pair {order} of {N_PAIRS}:  1) {BY_KEY[left].name}    2) "
                    f"{BY_KEY[right].name}")
                chosen = prompt("  which contributed more? [1/2]: ",
                                lambda t, a=left, b=right: parse_pick(t, a, b))
                picks.append(Pick(order, left, right, chosen))

        while True:
            form = TlxForm(dict(ratings), tuple(picks), spec)
            say("")
            say("Summary:")
            for line in form.summary_lines():
                say(line)

            say("  (1-6: change the rating of that scale, in the order above)")
            answer = prompt("Save this form? [y/n/1-6]: ", lambda t: parse_confirm(
                t, {str(i): i for i in range(1, len(KEYS) + 1)}, "1-6 to change a rating"))
            if answer == "save":
                return form
            if answer == "discard":
                say("Form discarded; nothing was saved.")
                return None
            rate(SUBSCALES[answer - 1])
    except _EndOfInput:
        say("")
        say("End of input: the form was not saved.")
        return None


def parse_confirm(text: str, changes: dict, hint: str):
    """The answer to "Save this form?": ``save`` for y/yes, ``discard`` for n/no, the value of a
    key of ``changes`` for that key; anything else is a :class:`TlxError` naming what to type
    (``hint`` says what the changes are)."""
    s = text.strip().lower()
    if s in ("y", "yes"):
        return "save"
    if s in ("n", "no"):
        return "discard"
    if s in changes:
        return changes[s]
    said = "empty entry" if not s else repr(text.strip())
    raise TlxError(f"{said}: type y to save, n to discard, or {hint}")


def _confirm_score(spec: TlxFormSpec, prompt, say) -> Optional[TlxForm]:
    """A score-only form: the block's WWL or raw TLX, shown and confirmed (or typed again)."""
    while True:
        score = prompt(f"The block's {spec.workload_name} [0 ... 100]: ",
                       lambda t: parse_score(t, spec))
        form = TlxForm.score_only(score, spec)
        say("")
        say("Summary:")
        for line in form.summary_lines():
            say(line)
        answer = prompt("Save this form? [y/n/c]: ", lambda t: parse_confirm(
            t, {"c": "change", "change": "change"}, "c to change it"))
        if answer == "save":
            return form
        if answer == "discard":
            say("Form discarded; nothing was saved.")
            return None
