"""Where a study stands, as data: per participant and session, trials done and remaining,
aborted attempts, attempts a crash left unrecorded, NASA-TLX forms missing or unresolved, and
trial files on disk that no record refers to. (``study status`` renders it:
:mod:`study.verbs.status`.)"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from study.storage import imports as _imports
from study.storage import ownership as _ownership
from study.storage import records as R
from study.storage.database import StudyDb
from study.storage.records import TRIALS_DIR
from study.storage.tlx_entry import tlx_mismatches


#: What a running session that no process runs now waits for (:class:`NextStep`).
NEXT_KINDS = ("tlx_form", "finish", "continue")


@dataclass(frozen=True)
class NextStep:
    """What ``resume=true`` does next for a session left running (its process stopped: Ctrl-C,
    a crash, the experimenter, an interrupted form).

    ``kind`` is ``tlx_form`` (paused in the NASA-TLX form of ``block``: the block's trials are
    done, its form is missing; resume takes it first, as ``study tlx`` can), ``finish`` (every
    trial done and every form entered, e.g. from paper: resume only ends the session) or
    ``continue`` (trials remain: resume continues at ``block`` trial ``trial``, running an
    attempt a crash left unrecorded again with the same seed).
    """

    kind: str
    block: Optional[int] = None
    trial: Optional[int] = None
    #: Trials still to run (0 for ``finish``; for ``tlx_form``, those after the form).
    trials_remaining: int = 0


@dataclass
class SessionStatus:
    id: int
    number: int
    status: str
    protocol: str
    started_at: str
    ended_at: Optional[str]
    trials_total: int
    trials_done: int
    aborted_attempts: int
    in_progress: list[str] = field(default_factory=list)
    tlx_missing: list[int] = field(default_factory=list)
    tlx_unresolved: list[str] = field(default_factory=list)
    #: For a running session: the process that runs it now (``pid N on host H ...``), when its
    #: owner may be alive with a fresh heartbeat, else None.
    running_now: Optional[str] = None
    #: For a running session no process runs now: what ``resume=true`` does next.
    next_step: Optional[NextStep] = None

    @property
    def trials_remaining(self) -> int:
        return self.trials_total - self.trials_done


@dataclass
class ParticipantStatus:
    code: str
    index: int
    synthetic: bool
    enrolled_at: str
    sessions: list[SessionStatus] = field(default_factory=list)


@dataclass
class StudyStatus:
    study: str
    path: str
    schema_version: int
    participants: list[ParticipantStatus] = field(default_factory=list)
    unreferenced_files: list[str] = field(default_factory=list)
    #: :meth:`StudyStore.import_info` of an imported study.
    imported: Optional[dict] = None


def study_status(db: StudyDb) -> StudyStatus:
    """The study's status (for an imported study, only what was imported).

    Parameters
    ----------
    db : StudyDb
        The study.

    Returns
    -------
    StudyStatus
    """
    st = StudyStatus(db.name, str(db.path), db.schema_version,
                     imported=_imports.import_info(db.conn))
    if st.imported is not None:
        return st
    referenced = {r[0] for r in db.conn.execute(
        "SELECT trial_file FROM trials WHERE trial_file IS NOT NULL")}
    for p in R.participants(db):
        ps = ParticipantStatus(p.code, p.index, p.synthetic, p.enrolled_at)
        for s in R.sessions(db, p.code):
            final = R.final_trials(db, s.id)
            aborted = db.conn.execute(
                "SELECT COUNT(*) FROM trials WHERE session_id = ? AND outcome = 'aborted'",
                (s.id,)).fetchone()[0]
            ss = SessionStatus(s.id, s.number, s.status, s.protocol, s.started_at,
                               s.ended_at, s.n_trials, len(final), int(aborted))
            ss.in_progress = [f"block {r['block']} trial {r['trial']} attempt "
                              f"{r['attempt']} (started {r['started_at']})"
                              for r in R.starts(db, s.id) if r["trial_id"] is None]
            forms: dict[int, list[dict]] = {}
            for f in R.tlx_forms(db, s.id):
                forms.setdefault(f["block"], []).append(f)
            for b in s.plan["blocks"]:
                if not b["tlx"]:
                    continue
                done = all((b["block"], t["trial"]) in final for t in b["trials"])
                fs = forms.get(b["block"], [])
                if not fs:
                    if done:
                        ss.tlx_missing.append(b["block"])
                    continue
                status = fs[0]["status"]
                if status == "pending":
                    ss.tlx_unresolved.append(
                        f"block {b['block']}: paper entry {fs[0]['entry']} only; the second "
                        "entry is missing")
                elif status == "mismatch":
                    n = len(tlx_mismatches(db, s.id, b["block"]))
                    ss.tlx_unresolved.append(
                        f"block {b['block']}: entries 1 and 2 differ in {n} value(s)")
            if s.status == "running":
                _running(db, s, ss, final)
            ps.sessions.append(ss)
        st.participants.append(ps)
    tdir = db.folder / TRIALS_DIR
    if tdir.is_dir():
        for f in sorted(tdir.rglob("*.trial.zip")):
            rel = f.relative_to(db.folder).as_posix()
            if rel not in referenced:
                st.unreferenced_files.append(rel)
    return st


def _running(db: StudyDb, s, ss: SessionStatus, final) -> None:
    """Who runs a running session now, or what resuming it does next."""
    owner = _ownership.live_owner(db, s.id)
    if owner is not None and owner.heartbeat_age_s() < _ownership.STALE_AFTER_S:
        ss.running_now = owner.describe()
        return
    nxt = next(((b["block"], t["trial"]) for b in s.plan["blocks"] for t in b["trials"]
                if (b["block"], t["trial"]) not in final), None)
    if ss.tlx_missing:
        ss.next_step = NextStep("tlx_form", ss.tlx_missing[0],
                                trials_remaining=ss.trials_remaining)
    elif nxt is None:
        ss.next_step = NextStep("finish")
    else:
        ss.next_step = NextStep("continue", nxt[0], nxt[1],
                                trials_remaining=ss.trials_remaining)
