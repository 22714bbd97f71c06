"""Finding the trials whose intact file is in place but whose row is not: the written,
checksummed trial file is the trial, and its row is recovered from it.

Two ways a row goes missing:

- **uncommitted**: the process died after the file was linked into place and before its row was
  committed; the attempt's start is recorded (``trial_starts``), its row is not;
- **unrecorded**: the database lost what its write-ahead log held (the ``-wal`` file deleted or
  lost with a copy of the folder), so neither the start nor the row is there; the file's name
  (``sNN-bNN-tNN-aN.trial.zip``) and manifest say which attempt it was.

A file is recovered only when it is intact (its arrays match the manifest's checksum) and its
manifest is the planned attempt's (trial ID, seed, condition, pegs); anything else is reported and
kept untouched. Recovery itself (reading the result, computing its measures, committing) is
``study.session.recovery``; this module only finds and checks, and changes nothing.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from contracts.files import TRIALS_DIR
from study.storage import records as R
from study.storage.records import Session, StartedTrial

#: The harness's trial file names (``study.storage.records.trial_file_rel``).
FILE_NAME = re.compile(r"^s(\d{2,})-b(\d{2,})-t(\d{2,})-a(\d+)\.trial\.zip$")

#: Kinds of recovery.
UNCOMMITTED = "uncommitted"
UNRECORDED = "unrecorded"


@dataclass(frozen=True)
class Recoverable:
    """An attempt whose row can be recovered from its intact trial file."""

    spec: StartedTrial
    kind: str   # UNCOMMITTED or UNRECORDED

    @property
    def path(self) -> Path:
        return self.spec.file_path

    def describe(self, whose: str = "its") -> str:
        """What went missing, e.g. ``its row was never committed`` (``whose`` begins it)."""
        return (f"{whose} row was never committed" if self.kind == UNCOMMITTED else
                f"{whose} start and row were lost with the database's write-ahead log")


@dataclass(frozen=True)
class Unrecoverable:
    """A trial file no row names that cannot be recovered, with why (kept as it is)."""

    file: str   # relative to the study folder
    message: str


def file_mismatch(spec: StartedTrial, manifest: dict) -> Optional[str]:
    """What in a trial file's manifest differs from the planned attempt, or None."""
    pegs = manifest.get("pegs") or {}
    want = {"trial_id": spec.trial_id, "seed": spec.seed, "condition": spec.condition,
            "origin": spec.peg_from, "target": spec.peg_to}
    got = {"trial_id": manifest.get("trial_id"), "seed": manifest.get("seed"),
           "condition": manifest.get("condition"), "origin": pegs.get("origin"),
           "target": pegs.get("target")}
    bad = [f"{k} {got[k]!r} (planned {want[k]!r})" for k in want if got[k] != want[k]]
    return None if not bad else "it is not the planned attempt: " + ", ".join(bad)


def _check(spec: StartedTrial) -> Optional[str]:
    """Why the attempt's file cannot be recovered, or None when it can."""
    from study.trialfile import TrialFileError, read_trial

    try:
        record = read_trial(spec.file_path, verify=True)
    except (TrialFileError, OSError) as exc:
        return f"unreadable or corrupt ({exc})"
    return file_mismatch(spec, record.manifest)


def session_recovery(db, session: Session) -> tuple[list[Recoverable], list[Unrecoverable]]:
    """The recoverable attempts of a running session, in plan order, and the files of the
    session that no row names and that cannot be recovered.

    Parameters
    ----------
    db : study.storage.database.StudyDb
    session : Session

    Returns
    -------
    (list of Recoverable, list of Unrecoverable)
    """
    if session.status != "running":
        return [], []
    rows = {(r["block"], r["trial"], r["attempt"]) for r in R.trials(db, session.id)}
    starts = {(r["block"], r["trial"], r["attempt"]): r for r in R.starts(db, session.id)}
    found: dict[tuple[int, int, int], str] = {}
    for key, r in starts.items():
        if r["trial_id"] is None:
            found[key] = UNCOMMITTED
    bad: list[Unrecoverable] = []
    folder = db.folder / TRIALS_DIR / session.participant
    n_blocks = {b["block"]: len(b["trials"]) for b in session.plan["blocks"]}
    if folder.is_dir():
        for path in sorted(folder.iterdir()):
            m = FILE_NAME.match(path.name)
            if m is None or int(m.group(1)) != session.number:
                continue
            key = (int(m.group(2)), int(m.group(3)), int(m.group(4)))
            if key in rows or key in starts:
                continue
            if key[0] not in n_blocks or not 1 <= key[1] <= n_blocks[key[0]]:
                bad.append(Unrecoverable(path.relative_to(db.folder).as_posix(),
                                         f"names block {key[0]} trial {key[1]}, which session "
                                         f"{session.number}'s plan does not have"))
                continue
            found[key] = UNRECORDED
    out = []
    for key in sorted(found):
        spec = R.trial_spec(db, session, *key, (starts[key]["started_at"]
                                                 if key in starts else None))
        if not spec.file_path.is_file():
            continue   # an attempt that died before its file: resume records it as aborted
        why = _check(spec)
        if why is None:
            out.append(Recoverable(spec, found[key]))
        else:
            bad.append(Unrecoverable(spec.file_rel, why))
    return out, bad


def recoverable(db) -> list[Recoverable]:
    """Every recoverable attempt of the study's running sessions."""
    out = []
    for s in R.sessions(db):
        out.extend(session_recovery(db, s)[0])
    return out


def unrecoverable(db) -> list[Unrecoverable]:
    """Every file of the study's running sessions that no row names and that cannot be
    recovered, with why."""
    out = []
    for s in R.sessions(db):
        out.extend(session_recovery(db, s)[1])
    return out
