"""Where a study stands: its participants, their sessions and state, trials done and remaining,
attempts aborted or left in progress by a crash, NASA-TLX forms missing, and paper forms whose
double entry is not yet resolved.

    study status study=NAME
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from omegaconf import MISSING

from contracts.text import printable
from study.storage.config import StorageConfig
from study.storage.status import NextStep, StudyStatus
from study.verbs._records import open_store, require_study


@dataclass
class StatusConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    storage: StorageConfig = MISSING

    def __post_init__(self) -> None:
        require_study(self.study)


def register(cs) -> None:
    cs.store(name="base_status", node=StatusConfig)


def run(cfg: StatusConfig):
    with open_store(cfg.storage, cfg.study) as store:
        st = store.status()
    # stored text (an import's actor and paths, who entered a form) is shown escaped
    print("\n".join(printable(line) for line in status_lines(st)))
    return st


def status_lines(st: StudyStatus) -> list[str]:
    """The study's status (:meth:`StudyStore.status`) as the lines ``study status`` prints.

    Parameters
    ----------
    st : StudyStatus
        What :meth:`study.storage.StudyStore.status` returned.

    Returns
    -------
    list[str]
        One line for the study, then per participant and session; for an imported study, where
        its records came from.
    """
    if st.imported is not None:
        imp = st.imported
        src = ", ".join(f"{k} {v.get('path', '?')}" for k, v in imp["sources"].items())
        return [f"study {st.study} ({st.path}, schema v{st.schema_version}): imported "
                f"{imp['imported_at']} by {imp['actor']} from {src}",
                f"  {imp['rows']['trials']} trial row(s), {imp['rows']['tlx']} NASA-TLX "
                f"form(s), {imp['rows']['participants'] or 'no'} participant row(s); "
                "sessions were run outside this harness"]
    n_syn = sum(p.synthetic for p in st.participants)
    out = [f"study {st.study} ({st.path}, schema v{st.schema_version}): "
           f"{len(st.participants)} participant(s), {n_syn} synthetic"]
    for p in st.participants:
        kind = "synthetic" if p.synthetic else "person"
        out.append(f"  {p.code} (index {p.index}, {kind}, enrolled {p.enrolled_at})"
                   + ("" if p.sessions else ": no session yet"))
        for s in p.sessions:
            out.append(f"    session {s.number} [{s.status}] protocol {s.protocol}: trials "
                       f"{s.trials_done}/{s.trials_total} done, {s.trials_remaining} "
                       f"remaining, {s.aborted_attempts} aborted attempt(s)")
            for t in s.in_progress:
                out.append(f"      in progress, not recorded (crash?): {t}")
            if s.tlx_missing:
                out.append("      NASA-TLX missing for block(s) "
                           + ", ".join(map(str, s.tlx_missing)))
            for u in s.tlx_unresolved:
                out.append(f"      NASA-TLX unresolved: {u}")
            if s.running_now:
                out.append(f"      running now: {s.running_now}")
            elif s.next_step is not None:
                out.append("      " + next_step_line(s.next_step, st.study, p.code))
    missing = sum(len(s.tlx_missing) for p in st.participants for s in p.sessions)
    unresolved = sum(len(s.tlx_unresolved) for p in st.participants for s in p.sessions)
    out.append(f"NASA-TLX: {missing} form(s) missing, {unresolved} double entr(ies) "
               "unresolved")
    if st.unreferenced_files:
        out.append(f"{len(st.unreferenced_files)} trial file(s) on disk not referenced by "
                   "any record (written just before a crash): "
                   + ", ".join(st.unreferenced_files[:5])
                   + (" ..." if len(st.unreferenced_files) > 5 else ""))
    return out


def next_step_line(step: NextStep, study: str, participant: str) -> str:
    """What resuming a session left running does next, as ``study status`` says it.

    Examples
    --------
    >>> next_step_line(NextStep("finish"), "pilot", "P01")
    'all trials done and all forms entered: resume=true to finish the session'
    """
    if step.kind == "tlx_form":
        then = (f"and continue ({step.trials_remaining} trial(s) left)"
                if step.trials_remaining else "and finish the session")
        return (f"paused in the NASA-TLX form of block {step.block}: resume=true to take it "
                f"{then}, or enter it with 'study tlx study={study} participant={participant} "
                f"block={step.block}'")
    if step.kind == "finish":
        return "all trials done and all forms entered: resume=true to finish the session"
    return (f"stopped before block {step.block} trial {step.trial}: resume=true to continue "
            f"({step.trials_remaining} trial(s) left)")
