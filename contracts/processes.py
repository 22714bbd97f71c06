"""Processes on this machine, as the crash-safe writers need to know them: whether the process
that left a temporary file, a staging folder or a session's ownership behind is still alive."""
from __future__ import annotations

import os


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine (one of another user counts).

    Parameters
    ----------
    pid : int

    Returns
    -------
    bool
        False for a pid that is not positive or names no process.
    """
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, OSError):
        return False
    return True
