"""Take a NASA-TLX form for one block of a participant's session.

At the prompt (the participant answers; it shows a summary and asks to confirm before saving):

    study tlx study=NAME participant=P01 block=3

From a paper form typed into a file (double data entry: type the sheet in twice, ideally by two
people; the entries count once they agree, and ``study correct`` fixes the wrong one):

    study tlx study=NAME participant=P01 block=3 file=sheet.yaml entry=1 entered_by=AB
    study tlx study=NAME participant=P01 block=3 file=sheet2.yaml entry=2 entered_by=CD

Both follow the NASA-TLX form the study's protocol declares (``protocol.tlx``: ratings in steps
of 5, of 1 or continuous; weighted or raw; the six ratings or only the block's score), and an
entry off that form is refused in one line before anything is written. The file format is
documented in ``study.tlx.paper``; ``template=true`` prints an empty one to fill in (of the
study's form with ``study=NAME``). The printable sheet the participant fills in, with the pairs in
the order the file lists them:

    study tlx sheet=P01-block3.pdf participant=P01 block=3 [study=NAME] [overwrite=true]
 The form is never shown the block's condition (the placebo condition stays
blind). It never prompts inside a --multirun job, nor with stdin not a terminal unless
``allow_piped_input=true``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from omegaconf import MISSING

from contracts.errors import require
from contracts.tlx_form import DEFAULT_FORM
from contracts.text import printable
from study.errors import UserError
from study.protocol.participants import WHO_ALLOWED, is_who
from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_prompt_possible, require_study


@dataclass
class TlxVerbConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    #: The participant's ID (e.g. P01).
    participant: Optional[str] = None
    #: Block number (from 1, in the order the participant did them).
    block: Optional[int] = None
    #: Session number of the participant (default: the latest).
    session: Optional[int] = None
    #: A paper form typed into a file (see study.tlx.paper); without it, the form is asked.
    file: Optional[str] = None
    #: Double data entry of a paper form: 1 or 2.
    entry: int = 1
    #: Who typed the form in (required for paper forms; at the prompt, "participant").
    entered_by: Optional[str] = None
    #: Read the answers from stdin even when it is not a terminal (scripted entry, tests).
    allow_piped_input: bool = False
    #: Print an empty paper-form file to fill in (of the study's NASA-TLX form with study=NAME)
    #: and exit.
    template: bool = False
    #: Write the printable paper form (PDF) for participant=ID block=K to this file and exit
    #: (of the study's NASA-TLX form with study=NAME).
    sheet: Optional[str] = None
    #: Replace an existing sheet= file.
    overwrite: bool = False
    storage: StorageConfig = MISSING

    def __post_init__(self) -> None:
        if self.template:
            return
        if self.sheet is not None:
            require(str(self.sheet).lower().endswith(".pdf"), "sheet", self.sheet,
                    "a PDF file to write: sheet=FILE.pdf")
            require(bool(self.participant), "participant", self.participant,
                    "required with sheet=: participant=ID (printed on the sheet)")
            require(self.block is not None and self.block >= 1, "block", self.block,
                    "required with sheet=: block=K (blocks count from 1)")
            return
        require_study(self.study)
        require(bool(self.participant), "participant", self.participant,
                 "required: participant=ID")
        require(self.block is not None and self.block >= 1, "block", self.block,
                 "required: block=K (blocks count from 1)")
        require(self.entry in (1, 2), "entry", self.entry, "1 or 2 (double data entry)")
        require(self.file is not None or self.entry == 1, "entry", self.entry,
                 "a second entry is for paper forms: give file=PATH")
        require(self.entered_by is None or is_who(self.entered_by), "entered_by",
                self.entered_by, WHO_ALLOWED)


def register(cs) -> None:
    cs.store(name="base_tlx", node=TlxVerbConfig)


def run(cfg: TlxVerbConfig):
    from study.tlx.paper import read_paper_form, template

    if cfg.sheet is not None:
        from study.tlx.sheet import write_sheet

        if cfg.study is None:
            spec = DEFAULT_FORM
        else:
            with open_store(cfg.storage, cfg.study) as store:
                spec = store.tlx_form_spec()
        out = write_sheet(cfg.sheet, participant=cfg.participant, block=cfg.block,
                          study=cfg.study, spec=spec, overwrite=cfg.overwrite)
        print(f"wrote {out}: the NASA-TLX paper form ({spec.id}) for {cfg.participant} block "
              f"{cfg.block}")
        return out
    if cfg.template:
        if cfg.study is None:
            print(template(), end="")
        else:
            with open_store(cfg.storage, cfg.study) as store:
                print(template(store.tlx_form_spec()), end="")
        return None
    with open_store(cfg.storage, cfg.study) as store:
        if store.imported:
            raise UserError(f"study {cfg.study} was imported (study import): its records are "
                            f"read-only, and its NASA-TLX forms are those of its tlx table")
        session = store.find_session(cfg.participant, cfg.session)
        if cfg.file is not None:
            if not cfg.entered_by:
                raise UserError("entered_by=... is required for a paper form (who typed it in, "
                                "e.g. initials)")
            store.check_tlx_open(session.id, cfg.block, source="file", entry=cfg.entry)
            form = read_paper_form(cfg.file, participant=cfg.participant, block=cfg.block,
                                   spec=store.tlx_form_spec(session.id))
            res = store.add_tlx(session.id, cfg.block, form, source="file", entry=cfg.entry,
                                entered_by=cfg.entered_by, source_file=cfg.file)
            _report_paper(cfg, res)
            return res
        return _interactive(store, session, cfg)


def _report_paper(cfg: TlxVerbConfig, res) -> None:
    who = f"{cfg.participant} block {cfg.block}"
    if res.status == "pending":
        other = 2 if res.entry == 1 else 1
        print(f"{who}: paper entry {res.entry} recorded; it counts once entry {other} is typed "
              "in and agrees")
    elif res.status == "confirmed":
        print(f"{who}: paper entry {res.entry} recorded; entries 1 and 2 agree: the form counts")
    else:
        print(f"{who}: paper entry {res.entry} recorded, but entries 1 and 2 differ "
              f"({len(res.mismatches)}):")
        for m in res.mismatches:
            print(printable(f"  - {m}"))
        print("Check the paper original, then fix the wrong entry: study correct "
              f"study={cfg.study} target=tlx participant={cfg.participant} block={cfg.block} "
              "entry=N field=FIELD value=VALUE reason=... by=...")


def _interactive(store, session, cfg: TlxVerbConfig):
    from study.tlx.form import run_form
    from study.tlx.scales import presentation_rng

    require_prompt_possible("tlx", cfg.allow_piped_input)
    store.check_tlx_open(session.id, cfg.block, source="cli")
    rng = presentation_rng(session.study_seed or 0, session.participant_index, cfg.block)
    spec = store.tlx_form_spec(session.id)
    form = run_form(rng, title=f"NASA-TLX: participant {cfg.participant}, block {cfg.block}",
                    spec=spec)
    if form is None:
        raise UserError(f"NASA-TLX for {cfg.participant} block {cfg.block} was not saved")
    res = store.add_tlx(session.id, cfg.block, form, source="cli",
                        entered_by=cfg.entered_by or "participant")
    scores = ", ".join(f"{name} {v:.2f}" for name, v in (("WWL", form.wwl),
                                                        ("raw TLX", form.raw_tlx))
                       if v is not None)
    print(f"saved: {cfg.participant} block {cfg.block}, {scores}")
    return res
