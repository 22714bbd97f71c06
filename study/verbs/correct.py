"""Correct one recorded value, with the reason, who and when kept in the study's audit log (the old
and new value of every changed column). Records are never deleted or silently replaced.

    study correct study=NAME target=tlx participant=P01 block=3 entry=2 field=mental value=55 \\
        reason="typo; checked against the paper sheet" by=AB
    study correct study=NAME target=tlx ... field=pick7 value=effort reason=... by=...
    study correct study=NAME target=participant participant=P01 field=handedness value=left ...
    study correct study=NAME target=trial participant=P01 block=2 trial=1 attempt=1 \\
        field=outcome value=failed:timeout reason=... by=...

A reason with a comma needs Hydra's quotes: ``"reason='typo, checked against the sheet'"``. A
reason or value is text of at most 500 characters without control characters (no escape
sequences, tabs or line breaks), refused in one line otherwise. ``target=audit`` prints the audit
log instead (optionally for one participant's records), every stored text through
:func:`contracts.text.printable`, so control characters show as escapes (``\x1b``) and never
reach the terminal as such.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from omegaconf import MISSING

from contracts.errors import require
from contracts.text import REASON_MAX, check_text, printable
from study.protocol.participants import WHO_ALLOWED, is_who
from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_study

TARGETS = ("tlx", "trial", "participant", "audit")


@dataclass
class CorrectConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    #: What to correct: tlx (a NASA-TLX entry), trial, participant (a metadata field); or audit
    #: to list the audit log.
    target: Optional[str] = None
    #: The participant whose record is corrected (or whose audit log is listed).
    participant: Optional[str] = None
    #: Session number (default: the participant's latest).
    session: Optional[int] = None
    #: Block number (target=tlx or trial).
    block: Optional[int] = None
    #: Trial number within the block (target=trial).
    trial: Optional[int] = None
    #: Attempt of that trial (target=trial).
    attempt: int = 1
    #: Entry of a double-entered paper form: 1 or 2 (target=tlx).
    entry: int = 1
    #: The field to correct: a TLX scale (mental, ...) or pair (pick7), or the score of a
    #: score-only TLX form (wwl, raw_tlx), a trial column (outcome, ...), or a participant
    #: metadata field.
    field: Optional[str] = None
    #: The new value (text of at most 500 characters, no control characters).
    value: Optional[str] = None
    #: Why (required; kept in the audit log): text of at most 500 characters, no control
    #: characters.
    reason: Optional[str] = None
    #: Who corrects: initials or a short name, at most 64 characters (kept in the audit log).
    by: Optional[str] = None
    storage: StorageConfig = MISSING

    def __post_init__(self) -> None:
        require_study(self.study)
        require(self.target in TARGETS, "target", self.target, f"one of {', '.join(TARGETS)}")
        if self.target == "audit":
            return
        require(bool(self.participant), "participant", self.participant,
                 "required: participant=ID")
        if self.target in ("tlx", "trial"):
            require(self.block is not None, "block", self.block, "required: block=K")
        if self.target == "trial":
            require(self.trial is not None, "trial", self.trial, "required: trial=K")
        require(bool(self.field), "field", self.field, "required: field=NAME")
        require(self.value is not None, "value", self.value, "required: value=...")
        check_text("value", str(self.value), REASON_MAX)
        require(bool(self.reason and str(self.reason).strip()), "reason", self.reason,
                 "required: why the value is corrected")
        check_text("reason", str(self.reason), REASON_MAX)
        require(bool(self.by and str(self.by).strip()), "by", self.by,
                 "required: who makes the correction")
        require(is_who(self.by), "by", self.by, WHO_ALLOWED)


def register(cs) -> None:
    cs.store(name="base_correct", node=CorrectConfig)


def run(cfg: CorrectConfig):
    with open_store(cfg.storage, cfg.study) as store:
        if cfg.target == "audit":
            return _print_audit(store, cfg.participant)
        if cfg.target == "participant":
            before = store.get_participant(cfg.participant)
            p = store.correct_participant(cfg.participant, cfg.field, cfg.value,
                                          reason=cfg.reason, actor=cfg.by)
            old = before.metadata.get(cfg.field) if before else None
            print(printable(f"{cfg.participant}: {cfg.field} {old!r} -> "
                            f"{p.metadata.get(cfg.field)!r} (recorded in the audit log)"))
            return p
        session = store.find_session(cfg.participant, cfg.session)
        if cfg.target == "tlx":
            res = store.correct_tlx(session.id, cfg.block, cfg.entry, cfg.field, cfg.value,
                                    reason=cfg.reason, actor=cfg.by)
            print(printable(f"{cfg.participant} block {cfg.block} entry {cfg.entry}: "
                            f"{cfg.field} set to {cfg.value} (recorded in the audit log); form "
                            f"status: {res.status}"))
            for m in res.mismatches:
                print(printable(f"  still differs: {m}"))
            return res
        row = store.correct_trial(session.id, cfg.block, cfg.trial, cfg.attempt, cfg.field,
                                  cfg.value, reason=cfg.reason, actor=cfg.by)
        print(printable(f"{cfg.participant} block {cfg.block} trial {cfg.trial} attempt "
                        f"{cfg.attempt}: now {row['outcome']} ({row['reason']}) (recorded in "
                        "the audit log)"))
        return row


def _print_audit(store, participant: Optional[str]):
    rows = store.audit_log()
    if participant:
        p = store.get_participant(participant)
        ids = {("participants", p.id)} if p else set()
        sids = {s.id for s in store.sessions(participant)}
        for table in ("trials", "tlx_forms", "trial_starts"):
            for r in store.conn.execute(f"SELECT id FROM {table} WHERE session_id IN "
                                        f"({','.join('?' * len(sids))})", tuple(sids)):
                ids.add((table, r[0]))
        ids |= {("sessions", sid) for sid in sids}
        rows = [r for r in rows if (r["table_name"], r["row_id"]) in ids]
    for r in rows:
        what = (f"{r['field']}: {r['old_value']!r} -> {r['new_value']!r}" if r["action"] == "update"
                else "inserted")
        # stored text (an older record's, an import's) may hold escape sequences: shown escaped
        print(printable(f"{r['at']}  {r['table_name']}#{r['row_id']}  {what}  by {r['actor']}: "
                        f"{r['reason']}"))
    return rows
