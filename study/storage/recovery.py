"""Recovering trials whose file was written but whose row was never committed (the process died
between the two): the intact file holds what the row needs. ``study verify repair=true``
commits them; nothing is overwritten, and every recovery is in the audit log."""
from __future__ import annotations

from pathlib import Path

from study.storage.records import TrialSpec
from study.storage.verification import check_trial_file


def recoverable(store) -> list[tuple[TrialSpec, Path]]:
    """Attempts started and never recorded whose trial file is in place and intact."""
    out = []
    for session in store.sessions():
        for spec in store.in_progress(session.id):
            if spec.file_path.is_file() and check_trial_file(spec.file_path, None) is None:
                out.append((spec, spec.file_path))
    return out

