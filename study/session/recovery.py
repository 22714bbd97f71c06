"""Recovering a session's trials from their intact files: the row a crash (or a lost
write-ahead log) kept from being committed is committed from the file, as the session would have
committed it, with the recovery in the audit log. ``study run ... resume=true`` recovers before
it records the attempt in progress as aborted; ``study verify repair=true`` recovers too.

The file is the trial: its outcome and completion time are the manifest's, its measures are
computed from its arrays (``study.sim.measures``), its SHA-256 is taken before and after it is
checked, and the attempt's times are the file's (its written time, less the trial's wall time for
a start that was lost)."""
from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone

from study.storage.recovery import UNRECORDED, Recoverable, Unrecoverable, session_recovery


@dataclass
class SessionRecovery:
    """What a recovery of one session did."""

    recovered: list[Recoverable] = field(default_factory=list)
    #: files no row names that could not be recovered (kept as they are), with why
    unrecoverable: list[Unrecoverable] = field(default_factory=list)
    #: (file, why) of recoverable files whose commit was refused
    refused: list[tuple[str, str]] = field(default_factory=list)
    #: blocks over whose NASA-TLX form is not stored, after rows were lost with the WAL
    forms_missing: list[int] = field(default_factory=list)

    @property
    def wal_lost(self) -> bool:
        """Whether rows had been lost with the write-ahead log (some were rebuilt)."""
        return any(r.kind == UNRECORDED for r in self.recovered)


def _iso(t: datetime) -> str:
    return t.astimezone(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def recover_trial(store, rec: Recoverable, *, actor: str, why: str) -> int:
    """Commit one recoverable attempt from its file.

    Parameters
    ----------
    store : study.storage.StudyStore
    rec : Recoverable
    actor, why : str
        Who recovers and why, as the audit log records them.

    Returns
    -------
    int
        The new trial row's id.
    """
    from study.closed_loop import study_tolerance
    from study.sim.measures import trial_measures
    from study.sim.result import read_result
    from study.trialfile import file_sha256

    sha = file_sha256(rec.path)
    result = read_result(rec.path, verify=True)
    if file_sha256(rec.path) != sha:
        from study.storage import StorageError

        raise StorageError(f"{rec.spec.file_rel} changed while it was read; not recovered")
    metrics = trial_measures(result, study_tolerance(store.folder)).to_dict()
    written = datetime.fromtimestamp(rec.path.stat().st_mtime, timezone.utc)
    if rec.kind == UNRECORDED:
        started = _iso(written - timedelta(seconds=max(0.0, float(result.wall_time_s or 0))))
        return store.rebuild_trial(rec.spec, result.outcome, started_at=started,
                                   ended_at=_iso(written),
                                   completion_time_s=result.completion_time_s,
                                   file_sha256=sha, metrics=metrics, why=why, actor=actor)
    return store.commit_trial(rec.spec, result.outcome,
                              completion_time_s=result.completion_time_s,
                              trial_file=rec.spec.file_rel, file_sha256=sha, metrics=metrics,
                              ended_at=_iso(written), why=why, actor=actor)


def promote_complete_temporaries(store, session) -> list:
    """Link into place the trial files of attempts in progress that a killed writer had fully
    written and synced under their temporary name (``.NAME.PID.tmp``) but not yet linked: a
    temporary file that reads back whole, with its arrays' checksum and the planned attempt's
    manifest, is the trial. Anything else is left for ``remove_stale_partial_writes``.

    Returns
    -------
    list of StartedTrial
        The attempts whose file was linked into place.
    """
    from contracts.processes import pid_alive
    from study.storage.recovery import file_mismatch
    from study.trialfile import TrialFileError, link_into_place, read_trial

    out = []
    for spec in store.in_progress(session.id):
        if spec.file_path.exists():
            continue
        for tmp in sorted(spec.file_path.parent.glob(f".{spec.file_path.name}.*.tmp")):
            try:
                pid = int(tmp.name.rsplit(".", 2)[-2])
            except ValueError:
                continue
            if pid_alive(pid):
                continue
            try:
                record = read_trial(tmp, verify=True)
            except (TrialFileError, OSError):
                continue
            if file_mismatch(spec, record.manifest) is not None:
                continue
            link_into_place(tmp, spec.file_path)   # never over an existing file
            out.append(spec)
            break
    return out


def recover_session(store, session, *, actor: str, why: str) -> SessionRecovery:
    """Recover every recoverable attempt of a running session, in plan order.

    Parameters
    ----------
    store : study.storage.StudyStore
    session : study.storage.records.Session
    actor, why : str
        Who recovers and why (the audit log's reason gets what each file was).

    Returns
    -------
    SessionRecovery
    """
    from study.storage import StorageError

    out = SessionRecovery()
    found, out.unrecoverable = session_recovery(store.db, session)
    for rec in found:
        try:
            recover_trial(store, rec, actor=actor, why=f"{why}: {rec.spec.file_rel}, "
                                                      f"{rec.describe()}")
        except StorageError as exc:
            out.refused.append((rec.spec.file_rel, str(exc)))
            continue
        out.recovered.append(rec)
    if out.wal_lost:
        out.forms_missing = _forms_missing(store, session.id)
    return out


def _forms_missing(store, session_id: int) -> list[int]:
    """Blocks over (every trial final) that take a NASA-TLX form and have none stored."""
    s = store.session(session_id)
    final = {(r["block"], r["trial"]) for r in store.trials(session_id)
             if r["outcome"] != "aborted"}
    out = []
    for b in s.plan["blocks"]:
        over = all((b["block"], t["trial"]) in final for t in b["trials"])
        if over and b["tlx"] and not store.tlx_forms(session_id, b["block"]):
            out.append(b["block"])
    return out
