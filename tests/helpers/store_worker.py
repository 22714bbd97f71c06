"""A worker process for the crash and concurrency tests: runs (or resumes) a synthetic
participant's session in a study, printing one line per committed trial, flushed.

    python store_worker.py ROOT STUDY PARTICIPANT [--resume] [--frames N] [--index I]
"""
from __future__ import annotations

import argparse
import sys

from harness_helpers import enroll_and_start, run_session

from study.storage import StudyStore


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("root")
    ap.add_argument("study")
    ap.add_argument("participant")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--frames", type=int, default=0)
    ap.add_argument("--index", type=int, default=None)
    a = ap.parse_args()
    store = StudyStore.open(a.root, a.study, busy_timeout_s=60)
    if a.resume:
        session = store.latest_session(a.participant)
        marked = store.mark_aborted_in_progress(session.id, "crash")
        print(f"marked {len(marked)}", flush=True)
    else:
        _, session = enroll_and_start(store, a.participant, index=a.index)
    print(f"session {session.id}", flush=True)

    def committed(spec):
        print(f"committed {spec.block} {spec.trial} {spec.attempt}", flush=True)

    run_session(store, session.id, frames=a.frames, on_commit=committed)
    store.finish_session(session.id)
    print("done", flush=True)


if __name__ == "__main__":
    sys.exit(main())
