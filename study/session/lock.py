"""One owner per participant's session: an exclusive POSIX lock on
``<study folder>/locks/<participant>.lock``, held for as long as a ``study run`` works on that
participant. The operating system releases it when the owner exits or dies (SIGKILL, power
loss), so a crashed session can always be resumed, and a live one can never be taken over.

The lock file holds the owner's pid, host and start time, for the refusal message only: the lock
itself, not the file's content, decides. ``fcntl.lockf`` locks work across hosts on a shared
file system with working POSIX locks (NFS with lockd), as a Slurm study needs.
"""
from __future__ import annotations

import fcntl
import json
import os
import socket
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

from study.errors import UserError

LOCKS_DIR = "locks"


class SessionLocked(UserError):
    """Another live process runs this participant's session."""


class SessionLock:
    """Hold the lock of one participant's session (a context manager).

    Parameters
    ----------
    study_folder : Path
        The study's folder.
    participant : str
        The participant's ID.
    """

    def __init__(self, study_folder: Path, participant: str) -> None:
        self.path = Path(study_folder) / LOCKS_DIR / f"{participant}.lock"
        self.participant = participant
        self._fd: Optional[int] = None

    def acquire(self) -> "SessionLock":
        """Take the lock, or raise :class:`SessionLocked` naming who holds it."""
        self.path.parent.mkdir(mode=0o700, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _read_holder(fd)
            os.close(fd)
            raise SessionLocked(f"participant {self.participant}'s session is in use by "
                                f"{holder}; wait for it to end (or stop it) before running or "
                                f"resuming it here") from None
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                 "since": datetime.now(timezone.utc).isoformat(
                                     timespec="seconds")}).encode())
        os.fsync(fd)
        self._fd = fd
        return self

    def release(self) -> None:
        """Give the lock back (closing the file releases it)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "SessionLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _read_holder(fd: int) -> str:
    try:
        d = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return f"pid {d['pid']} on host {d['host']} (since {d['since']})"
    except (OSError, ValueError, KeyError):
        return "another process"
