"""Named kill points on the commit path, for the fault-injection tests and the crash soak.

Every step of the path from a finished trial (or an import) to a durable record calls
:func:`kill_point` with the step's name. It does nothing unless the environment variable
:data:`ENV` names that point: ``STUDY_KILL_AT=trial_file_linked`` SIGKILLs the process the
first time the point is reached, ``STUDY_KILL_AT=trial_row_committed:3`` the third time. A
SIGKILL is what a power loss or the out-of-memory killer does: no handler, no ``finally``, no
flush runs, so what survives is exactly what the code had made durable by then.
"""
from __future__ import annotations

import os
import signal

#: The environment variable naming the point to die at (``NAME`` or ``NAME:N``).
ENV = "STUDY_KILL_AT"

#: Every kill point, in the order a trial's or an import's records pass them.
POINTS: tuple[str, ...] = (
    "session_stored",        # the plan stored as a session, before its checkpoint
    "trial_file_written",    # the trial file's bytes synced under a temporary name
    "trial_file_linked",     # linked into place, the temporary name not yet removed
    "trial_folder_synced",   # the folder synced, the row not yet committed
    "trial_row_committed",   # the trial's row committed
    "tlx_form_stored",       # a block's NASA-TLX form committed, before the checkpoint
    "checkpoint_done",       # the write-ahead log checkpointed into the database file
    "import_files_copied",   # an import's trial files copied into the study, rows not stored
    "import_committed",      # an import's rows committed, before its files are published
)

_reached: dict[str, int] = {}


def kill_point(name: str) -> None:
    """Die here (SIGKILL) when :data:`ENV` names this point and its count is reached.

    Parameters
    ----------
    name : str
        One of :data:`POINTS`.
    """
    if name not in POINTS:
        raise ValueError(f"kill point {name!r} is unknown; allowed: {', '.join(POINTS)}")
    wanted = os.environ.get(ENV)
    if not wanted:
        return
    point, _, count = wanted.partition(":")
    if point != name:
        return
    _reached[name] = _reached.get(name, 0) + 1
    if _reached[name] == (int(count) if count else 1):
        os.kill(os.getpid(), signal.SIGKILL)
