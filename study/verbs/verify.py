"""Check a study's records and recover what can be recovered: ``study verify study=NAME``.

Checks the database (SQLite's integrity and foreign keys), the audit log against the rows it
logged, every trial file against its row (present, the SHA-256 recorded at its commit, the
manifest's array checksum), and the trial files no row names. Prints a summary table and every
problem, one line each; exit status 1 when there is any.

``repair=true`` records the trials whose file was written but whose row was never committed
(the process died between the two) from the intact file, as the commit would have, logged in the
audit log as a recovery by ``by=``. It never overwrites or deletes anything: a file of an attempt
that was already recorded as aborted (a resume came first) is reported and kept.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Optional

from omegaconf import MISSING

from contracts.errors import require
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
    from study.storage.recovery import recoverable
    from study.storage.verification import (Problem, audit_problems, database_problems,
                                            orphan_files, trial_file_problems)

    with open_store(cfg.storage, cfg.study) as store:
        recovered = []
        if cfg.repair:
            for spec, path in recoverable(store):
                record_recovered(store, spec, path, by=cfg.by)
                recovered.append(spec)
                print(f"recovered: {spec.label()} from {spec.file_rel} (audit: recovery by "
                      f"{cfg.by})")
        db_p = database_problems(store.db)
        audit_p = audit_problems(store.db)
        file_p, n_files = trial_file_problems(store.db, store.folder)
        pending = {spec.file_rel: spec for spec, _ in recoverable(store)}
        orphans = orphan_files(store.db, store.folder)
        orphan_p = [Problem("orphan_file", p.relative_to(store.folder).as_posix(),
                            _orphan_message(p.relative_to(store.folder).as_posix(), pending))
                    for p in orphans]
    rows = [("database", "integrity, foreign keys", len(db_p)),
            ("audit log", "every audited row against its log", len(audit_p)),
            ("trial files", f"{n_files} recorded file(s)", len(file_p)),
            ("files without a row", f"{len(orphans)} found", len(orphan_p))]
    _print_summary(cfg.study, rows)
    problems = db_p + audit_p + file_p + orphan_p
    for p in problems:
        print(f"  {p.check}: {p.subject}: {p.message}")
    if problems:
        print(f"study {cfg.study}: {len(problems)} problem(s)", file=sys.stderr)
        raise SystemExit(EXIT_PROBLEMS)
    print(f"study {cfg.study}: no problems")
    return {"problems": 0, "recovered": len(recovered)}


def _orphan_message(rel: str, pending: dict) -> str:
    if rel in pending:
        return (f"written for {pending[rel].label()}, whose row was never committed; "
                f"repair=true records it")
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


def record_recovered(store, spec, path, *, by: str) -> int:
    """Commit the row of ``spec`` from its intact trial file, as the session would have, with
    the recovery in the audit log.

    Returns
    -------
    int
        The new trial row's id.
    """
    from study.closed_loop import study_tolerance
    from study.sim.measures import trial_measures
    from study.sim.result import read_result

    result = read_result(path, verify=True)
    return store.commit_trial(spec, result.outcome,
                              completion_time_s=result.completion_time_s, trial_file=path,
                              metrics=trial_measures(result, study_tolerance(store.folder))
                              .to_dict(),
                              actor=f"{by} (recovery: study verify repair=true)")
