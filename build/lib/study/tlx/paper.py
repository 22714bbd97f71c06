"""NASA-TLX forms filled on paper, typed into a small YAML file and entered with
``study tlx study=NAME participant=ID block=K file=PATH entry=1|2``.

Double data entry: the same sheet is typed in twice, preferably by two people (``entry=1`` and
``entry=2``). The second entry is compared with the first; mismatches are listed and both entries
stay unresolved (they do not count) until they agree, after checking the paper original and
correcting the wrong entry with ``study correct``.

File format (version 1)::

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

Subscale keys: mental, physical, temporal, performance, effort, frustration.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Optional

import yaml

from study.tlx.scales import KEYS, Pick, TlxError, TlxForm

FORMAT = "nasa-tlx-paper/1"



def parse_paper_form(data: Any, *, where: str = "form") -> tuple[TlxForm, dict]:
    """Validate parsed YAML data; return the form and its header (participant, block if given)."""
    if not isinstance(data, dict):
        raise TlxError(f"{where}: expected a mapping with format, ratings and picks")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise TlxError(f"{where}: format is {fmt!r}; this harness reads {FORMAT!r} files")
    unknown = sorted(set(data) - {"format", "participant", "block", "ratings", "picks"})
    if unknown:
        raise TlxError(f"{where}: unknown key {unknown[0]!r} (allowed: format, participant, "
                       "block, ratings, picks)")
    ratings = data.get("ratings")
    if not isinstance(ratings, dict):
        raise TlxError(f"{where}: ratings must be a mapping of the six subscales to 0-100")
    for k in ratings:
        if k not in KEYS:
            raise TlxError(f"{where}: ratings.{k}: not a subscale ({', '.join(KEYS)})")
    for k in KEYS:
        if k not in ratings:
            raise TlxError(f"{where}: ratings.{k} is missing")
    picks_data = data.get("picks")
    if not isinstance(picks_data, list):
        raise TlxError(f"{where}: picks must be a list of 15 [left, right, circled] entries")
    picks = []
    for i, item in enumerate(picks_data, start=1):
        if not (isinstance(item, list) and len(item) == 3
                and all(isinstance(x, str) for x in item)):
            raise TlxError(f"{where}: picks[{i}] must be [left, right, circled], got {item!r}")
        picks.append(Pick(i, *(x.strip().lower() for x in item)))
    if len(picks) != 15:
        raise TlxError(f"{where}: picks has {len(picks)} entries; a form has 15")
    try:
        form = TlxForm({k: ratings[k] for k in KEYS}, tuple(picks))
    except TlxError as exc:
        msg = str(exc)
        if msg.split(":")[0] in KEYS:
            msg = "ratings." + msg
        raise TlxError(f"{where}: {msg}") from None
    header = {k: data[k] for k in ("participant", "block") if k in data}
    return form, header


def read_paper_form(path: str | os.PathLike, *, participant: Optional[str] = None,
                    block: Optional[int] = None) -> TlxForm:
    """Read a paper-form file; if it names a participant or block they must match the given."""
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
    form, header = parse_paper_form(data, where=str(p))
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
    if participant is not None:
        data["participant"] = participant
    if block is not None:
        data["block"] = block
    data["ratings"] = dict(form.ratings)
    text = yaml.safe_dump(data, sort_keys=False)
    text += "picks:\n" + "".join(f"  - [{p.left}, {p.right}, {p.chosen}]\n" for p in form.picks)
    return text


def template() -> str:
    """A complete example file (all 15 pairs, in the canonical order) to copy and fill in."""
    from study.tlx.scales import PAIRS

    example = TlxForm({"mental": 55, "physical": 20, "temporal": 40, "performance": 25,
                       "effort": 50, "frustration": 30},
                      tuple(Pick(i, a, b, a) for i, (a, b) in enumerate(PAIRS, start=1)))
    head = ("# NASA-TLX paper form, typed in (study tlx ... file=PATH entry=1|2 entered_by=WHO)\n"
            "# ratings: 0-100 in steps of 5 (on paper: (mark count - 1) x 5); performance runs\n"
            "# 0 = Good to 100 = Poor. picks: the 15 pairs in the order printed on the sheet,\n"
            "# each as [left, right, circled].\n")
    return head + paper_form_yaml(example, participant="P01", block=3)
