"""Check a study's records and recover what can be recovered: ``study verify study=NAME``.

Checks the database (SQLite's integrity and foreign keys), the audit log against the rows it
logged, every trial file against its row (present, the SHA-256 recorded at its commit, the
manifest's array checksum), and the trial files no row names. Prints a summary table and every
problem, one line each; exit status 1 when there is any.

``repair=true`` records, from the intact file, the trials whose file was written but whose row
was never committed (the process died between the two) or was lost with the database's
write-ahead log, as the commit would have, logged in the audit log as a recovery by ``by=``
(``study.session.recovery``, as ``study run ... resume=true`` does); it names the NASA-TLX forms
of blocks rebuilt that way that are not in the database, to be entered again. A session whose
owner may still be alive is left to it. It never overwrites or deletes anything: a file of an
attempt that was already recorded as aborted (a resume came first), or that is not the planned
attempt, is reported and kept.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Optional

from omegaconf import MISSING

from contracts.errors import require
from contracts.text import printable
from study.protocol.participants import WHO_ALLOWED, is_who
from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_study

#: Exit status when a check finds a problem.
EXIT_PROBLEMS = 1


@dataclass
class VerifyConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    storage: StorageConfig = MISSING
    #: Record the trials whose intact file was written but never committed (a recovery).
    repair: bool = False
    #: Who repairs (recorded in the audit log with the recovery).
    by: str = "experimenter"

    def __post_init__(self) -> None:
        require_study(self.study)
        require(is_who(self.by), "by", self.by, WHO_ALLOWED)


def register(cs) -> None:
    cs.store(name="base_verify", node=VerifyConfig)


def run(cfg: VerifyConfig) -> dict:
    from study.storage.ownership import live_owner
    from study.storage.recovery import recoverable, unrecoverable
    from study.storage.verification import (Problem, audit_problems, database_problems,
                                            orphan_files, trial_file_problems)

    with open_store(cfg.storage, cfg.study) as store:
        recovered = []
        if cfg.repair:
            recovered = _repair(store, by=cfg.by, live_owner=live_owner)
        db_p = database_problems(store.db)
        audit_p = audit_problems(store.db)
        file_p, n_files = trial_file_problems(store.db, store.folder)
        pending = {r.spec.file_rel: r for r in recoverable(store.db)}
        kept = {u.file: u.message for u in unrecoverable(store.db)}
        orphans = orphan_files(store.db, store.folder)
        orphan_p = [Problem("orphan_file", p.relative_to(store.folder).as_posix(),
                            _orphan_message(p.relative_to(store.folder).as_posix(), pending,
                                            kept))
                    for p in orphans]
    rows = [("database", "integrity, foreign keys", len(db_p)),
            ("audit log", "every audited row against its log", len(audit_p)),
            ("trial files", f"{n_files} recorded file(s)", len(file_p)),
            ("files without a row", f"{len(orphans)} found", len(orphan_p))]
    _print_summary(cfg.study, rows)
    problems = db_p + audit_p + file_p + orphan_p
    for p in problems:  # a message may quote stored text: shown escaped
        print(printable(f"  {p.check}: {p.subject}: {p.message}"))
    if problems:
        print(f"study {cfg.study}: {len(problems)} problem(s)", file=sys.stderr)
        raise SystemExit(EXIT_PROBLEMS)
    print(f"study {cfg.study}: no problems")
    return {"problems": 0, "recovered": len(recovered)}


def _repair(store, *, by: str, live_owner) -> list:
    """Record every recoverable trial of the running sessions from its file; a session whose
    owner may still be alive is left to it. Prints one line per trial recovered, per file that
    cannot be, and per NASA-TLX form lost with the write-ahead log."""
    from study.session.recovery import promote_complete_temporaries, recover_session

    recovered = []
    for session in store.sessions():
        if session.status != "running":
            continue
        owner = live_owner(store.db, session.id)
        if owner is not None:
            print(f"not repaired: {session.participant}'s session {session.number} is owned by "
                  f"{owner.describe()}; its own resume recovers it")
            continue
        for spec in promote_complete_temporaries(store, session):
            print(f"linked: {spec.file_rel}, written whole under a temporary name before a "
                  f"crash")
        rec = recover_session(store, session, actor=f"{by} (recovery: study verify repair=true)",
                              why="study verify repair=true: trial recorded from its intact file")
        for r in rec.recovered:
            print(f"recovered: {r.spec.label()} from {r.spec.file_rel} ({r.describe()}; audit: "
                  f"recovery by {by})")
        for f, why in rec.refused:
            print(f"not recovered: {f}: {why}")
        for block in rec.forms_missing:
            print(f"lost: {session.participant} session {session.number} block {block}'s "
                  f"NASA-TLX form is not in the database (if it was entered, it was lost with "
                  f"the write-ahead log): re-enter it with 'study tlx study={store.name} "
                  f"participant={session.participant} block={block}', or resume the session "
                  f"(it is asked first)")
        recovered.extend(rec.recovered)
    if recovered:
        store.checkpoint()
    return recovered


def _orphan_message(rel: str, pending: dict, kept: dict) -> str:
    if rel in kept:
        return f"no row names it, and it cannot be recorded: {kept[rel]}; kept as it is"
    if rel in pending:
        return (f"written for {pending[rel].spec.label()}, {pending[rel].describe('whose')}; "
                f"repair=true records it (so does resuming the session)")
    return ("no row names it (its attempt was recorded without it, e.g. as aborted by a "
            "resume); kept as it is")


def _print_summary(study: str, rows: list[tuple[str, str, int]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"study verify: {study}")
    for col in ("check", "what", "problems"):
        table.add_column(col)
    for name, what, n in rows:
        table.add_row(name, what, str(n) if n else "0 (ok)")
    Console().print(table)
