"""NASA-TLX forms filled on paper, typed into a small YAML file and entered with
``study tlx study=NAME participant=ID block=K file=PATH entry=1|2``.

Double data entry: the same sheet is typed in twice, preferably by two people (``entry=1`` and
``entry=2``). The second entry is compared with the first; mismatches are listed and both entries
stay unresolved (they do not count) until they agree, after checking the paper original and
correcting the wrong entry with ``study correct``.

File format (version 1), for the default form (``weighted-step5-scales``)::

    format: nasa-tlx-paper/1
    participant: P01      # optional; when present it must match the command line
    block: 3              # optional; likewise
    ratings:              # 0-100 in steps of 5; on paper (mark count - 1) x 5
      mental: 55
      physical: 20
      temporal: 40
      performance: 25     # 0 = Good, 100 = Poor
      effort: 50
      frustration: 30
    picks:                # the 15 pairs in the order printed: [left, right, circled]
      - [mental, physical, mental]
      - [effort, temporal, effort]
      # ... 15 in all, every pair of the six scales once

The file follows the form the study's protocol declares (``protocol.tlx``,
:mod:`contracts.tlx_form`): ratings in steps of 1 or with decimals on a continuous line; no
``picks`` for the raw TLX; for a score-only form neither ``ratings`` nor ``picks`` but
``score: 54.2``, the block's WWL (weighted) or raw TLX (raw). An optional ``form:`` key (e.g.
``form: weighted-step5-score``) must name the declared form.

Subscale keys: mental, physical, temporal, performance, effort, frustration.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Optional

import yaml

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec
from study.tlx.scales import BY_KEY, KEYS, Pick, TlxError, TlxForm

FORMAT = "nasa-tlx-paper/1"
_HEADER = ("format", "form", "participant", "block")


def _keys_of(spec: TlxFormSpec) -> tuple[str, ...]:
    """The keys a file of form ``spec`` holds besides the header."""
    if not spec.per_scale:
        return ("score",)
    return ("ratings", "picks") if spec.has_picks else ("ratings",)


def _why_not(key: str, spec: TlxFormSpec) -> str:
    """Why a file of form ``spec`` cannot hold ``key``, when the key belongs to another form."""
    if key in ("ratings", "picks") and not spec.per_scale:
        return f"; the form {spec.id} records only the block's {spec.workload_name} (score)"
    if key == "picks":
        return f"; the raw TLX ({spec.id}) has no pairwise comparisons"
    if key == "score" and spec.per_scale:
        return f"; the form {spec.id} records the six ratings"
    return ""


def parse_paper_form(data: Any, *, where: str = "form",
                     spec: TlxFormSpec = DEFAULT_FORM) -> tuple[TlxForm, dict]:
    """Validate parsed YAML data against the declared form ``spec``; return the form and its
    header (participant, block if given)."""
    keys = _keys_of(spec)
    if not isinstance(data, dict):
        raise TlxError(f"{where}: expected a mapping with format, {', '.join(keys)}")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise TlxError(f"{where}: format is {fmt!r}; this harness reads {FORMAT!r} files")
    if "form" in data and str(data["form"]) != spec.id:
        raise TlxError(f"{where}: form is {data['form']!r}; the study's protocol declares "
                       f"the NASA-TLX form {spec.id!r}")
    unknown = sorted(set(data) - set(_HEADER) - set(keys))
    if unknown:
        raise TlxError(f"{where}: unknown key {unknown[0]!r} (allowed: "
                       f"{', '.join(_HEADER + keys)}){_why_not(unknown[0], spec)}")
    for k in ("participant", "block") + keys:
        if k in data and data[k] is None:
            raise TlxError(f"{where}: {k} is empty: fill it in from the paper sheet"
                           + (" or delete the line" if k in ("participant", "block") else ""))
    header = {k: data[k] for k in ("participant", "block") if k in data}
    if not spec.per_scale:
        if "score" not in data:
            raise TlxError(f"{where}: score is missing (the block's {spec.workload_name}, "
                           "0-100)")
        try:
            return TlxForm.score_only(data["score"], spec), header
        except TlxError as exc:
            raise TlxError(f"{where}: score: {str(exc).split(': ', 1)[1]}") from None
    ratings = data.get("ratings")
    if not isinstance(ratings, dict):
        raise TlxError(f"{where}: ratings must be a mapping of the six subscales to 0-100")
    for k in ratings:
        if k not in KEYS:
            raise TlxError(f"{where}: ratings.{k}: not a subscale ({', '.join(KEYS)})")
    for k in KEYS:
        if k not in ratings:
            raise TlxError(f"{where}: ratings.{k} is missing")
        if ratings[k] is None:
            raise TlxError(f"{where}: ratings.{k} is empty: fill in the rating from the paper "
                           "sheet")
    picks_data = data.get("picks") if spec.has_picks else []
    if not isinstance(picks_data, list):
        raise TlxError(f"{where}: picks must be a list of 15 [left, right, circled] entries")
    picks = []
    for i, item in enumerate(picks_data, start=1):
        if isinstance(item, list) and (len(item) == 2
                                       or (len(item) == 3 and item[2] is None)):
            raise TlxError(f"{where}: picks[{i}] has no circled entry: type the one circled "
                           "on the paper sheet as its third entry")
        if not (isinstance(item, list) and len(item) == 3
                and all(isinstance(x, str) for x in item)):
            raise TlxError(f"{where}: picks[{i}] must be [left, right, circled], got {item!r}")
        picks.append(Pick(i, *(x.strip().lower() for x in item)))
    if spec.has_picks and len(picks) != 15:
        raise TlxError(f"{where}: picks has {len(picks)} entries; a form has 15")
    try:
        form = TlxForm({k: ratings[k] for k in KEYS}, tuple(picks), spec)
    except TlxError as exc:
        msg = str(exc)
        if msg.split(":")[0] in KEYS:
            msg = "ratings." + msg
        raise TlxError(f"{where}: {msg}") from None
    return form, header


def read_paper_form(path: str | os.PathLike, *, participant: Optional[str] = None,
                    block: Optional[int] = None, spec: TlxFormSpec = DEFAULT_FORM) -> TlxForm:
    """Read a paper-form file of the declared form ``spec``; if it names a participant or
    block they must match the given.

    Parameters
    ----------
    path : path-like
        The file (format ``nasa-tlx-paper/1``).
    participant, block : optional
        What the command line names; the file's own header must agree.
    spec : TlxFormSpec
        The form the study's protocol declares.

    Returns
    -------
    TlxForm
    """
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise TlxError(f"cannot read {p}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "invalid YAML"
        mark = getattr(exc, "problem_mark", None)
        line = f" (line {mark.line + 1})" if mark is not None else ""
        raise TlxError(f"{p}: not valid YAML{line}: {first}") from None
    form, header = parse_paper_form(data, where=str(p), spec=spec)
    if (participant is not None and "participant" in header
            and str(header["participant"]) != participant):
        raise TlxError(f"{p}: the file is for participant {header['participant']!r}, not "
                       f"{participant!r}")
    if block is not None and "block" in header and header["block"] != block:
        raise TlxError(f"{p}: the file is for block {header['block']!r}, not {block}")
    return form


def paper_form_yaml(form: TlxForm, *, participant: Optional[str] = None,
                    block: Optional[int] = None) -> str:
    """The file text for ``form`` (tests, and a template for data entry)."""
    data: dict[str, Any] = {"format": FORMAT}
    if form.spec != DEFAULT_FORM:
        data["form"] = form.spec.id
    if participant is not None:
        data["participant"] = participant
    if block is not None:
        data["block"] = block
    if not form.spec.per_scale:
        data["score"] = form.score
        return yaml.safe_dump(data, sort_keys=False)
    data["ratings"] = dict(form.ratings)
    text = yaml.safe_dump(data, sort_keys=False)
    if form.spec.has_picks:
        text += "picks:\n" + "".join(f"  - [{p.left}, {p.right}, {p.chosen}]\n"
                                     for p in form.picks)
    return text


def template(spec: TlxFormSpec = DEFAULT_FORM) -> str:
    """An empty file of form ``spec`` to fill in from a paper sheet (``study tlx sheet=...``):
    every value is left empty, with comments saying how to fill it; a value left empty is
    refused at entry, naming the field. For a weighted form all 15 pairs, in the order the sheet
    prints them."""
    from study.tlx.sheet import sheet_pairs

    lines = ["# NASA-TLX paper form, typed in from the printed sheet (study tlx sheet=FILE.pdf)",
             "# and entered with: study tlx ... file=PATH entry=1|2 entered_by=WHO",
             f"# form {spec.id}. Fill in every empty value; one left empty is refused.",
             f"format: {FORMAT}"]
    if spec != DEFAULT_FORM:
        lines.append(f"form: {spec.id}")
    lines += ["participant:      # as printed on the sheet (optional: delete the line)",
              "block:            # likewise"]
    if not spec.per_scale:
        lines.append(f"score:            # the block's {spec.workload_name}, 0-100")
        return "\n".join(lines) + "\n"
    lines.append(f"# ratings: {spec.rating_rule}; performance runs 0 = Good to 100 = Poor.")
    if spec.step == 5:
        lines.append("# On the sheet: (mark count - 1) x 5, counting the marks from the left "
                     "end to the cross.")
    lines.append("ratings:")
    lines += [f"  {k}:" for k in BY_KEY]
    if spec.has_picks:
        lines += ["# picks: the 15 pairs in the order printed on the sheet, left and right as "
                  "printed;", "# type the circled one as the third entry.", "picks:"]
        lines += [f"  - [{a}, {b}, ]" for a, b in sheet_pairs(spec)]
    return "\n".join(lines) + "\n"
