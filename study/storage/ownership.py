"""The owner of a running session, recorded in the study database beside the lock.

``study run`` holds the session's lock file (``study.session.lock``) and, in the database, the
session's ``session_owners`` row: a random token, the owner's host and pid, since when, and a
heartbeat the owner refreshes every :data:`HEARTBEAT_S` seconds from a thread of its own. The
lock is the first guard; the row is the second, for when the lock file was removed by hand or the
study folder is on a file system whose locks do not work. A second process may claim the session
only when its owner is certainly gone:

- the owner ran on this host and its pid is no longer alive (a crash, Ctrl-C, SIGKILL): the
  claim proceeds;
- the heartbeat is fresh (younger than :data:`STALE_AFTER_S`): refused, naming the owner;
- the heartbeat is stale and the owner ran elsewhere, or its pid is alive (a hung process, or a
  pid reused): refused, naming the owner and saying how to take over deliberately
  (``takeover=true``), which the audit log records.

Every write of a session's records checks that its writer still owns the session
(:func:`require_owner`), so a process whose session was taken over stops at its next write.
The heartbeat rows are not audited (they change every few seconds); a takeover is.
"""
from __future__ import annotations

import json
import os
import socket
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Optional

from contracts.processes import pid_alive
from study.storage.database import StudyDb, now_iso, write
from study.storage.errors import StorageError

#: Seconds between two heartbeats of a session's owner.
HEARTBEAT_S = 2.0
#: A heartbeat older than this (seconds) is stale: its owner is hung or gone.
STALE_AFTER_S = 20.0


class SessionOwned(StorageError):
    """Another process owns the session (or owned it and may still be alive)."""


class SessionTakenOver(StorageError):
    """The session this process worked on was claimed by another process."""


@dataclass(frozen=True)
class Owner:
    """A session's owner as the database records it."""

    session_id: int
    token: str
    host: str
    pid: int
    since: str
    heartbeat_at: str

    def heartbeat_age_s(self) -> float:
        """Seconds since the last heartbeat."""
        return max(0.0, (datetime.now(timezone.utc) - _parse(self.heartbeat_at)).total_seconds())

    def is_gone(self) -> bool:
        """Whether the owner certainly no longer runs: it ran on this host and its pid is dead."""
        return self.host == socket.gethostname() and not pid_alive(self.pid)

    def describe(self) -> str:
        return (f"pid {self.pid} on host {self.host} (since {self.since}, last heartbeat "
                f"{self.heartbeat_age_s():.0f} s ago)")


def _parse(iso: str) -> datetime:
    return datetime.fromisoformat(iso.replace("Z", "+00:00"))


def owner(db: StudyDb, session_id: int) -> Optional[Owner]:
    """The session's recorded owner, or None."""
    r = db.conn.execute("SELECT * FROM session_owners WHERE session_id = ?",
                        (session_id,)).fetchone()
    if r is None:
        return None
    return Owner(r["session_id"], r["token"], r["host"], r["pid"], r["owner_since"],
                 r["heartbeat_at"])


def live_owner(db: StudyDb, session_id: int) -> Optional[Owner]:
    """The session's owner when it may still be alive (not :meth:`Owner.is_gone`), else None."""
    o = owner(db, session_id)
    return None if o is None or o.is_gone() else o


def claim(db: StudyDb, session_id: int, label: str, *, takeover: bool = False,
          stale_after_s: float = STALE_AFTER_S, actor: str = "harness") -> str:
    """Make this process the session's owner and return its token.

    Parameters
    ----------
    db : StudyDb
    session_id : int
    label : str
        The session as messages name it (``P01 session 1``).
    takeover : bool
        Take the session from an owner whose heartbeat is stale but who cannot be shown gone
        (another host, or a live pid); recorded in the audit log.
    stale_after_s : float
        Age after which a heartbeat is stale.

    Returns
    -------
    str
        The token every later write of this process checks (:func:`require_owner`).

    Raises
    ------
    SessionOwned
        The owner's heartbeat is fresh, or stale without ``takeover``.
    """
    token = uuid.uuid4().hex
    me_host, me_pid, now = socket.gethostname(), os.getpid(), now_iso()
    with write(db.conn, actor, f"claim {label}"):
        prev = owner(db, session_id)
        if prev is not None and not prev.is_gone():
            age = prev.heartbeat_age_s()
            if age < stale_after_s:
                raise SessionOwned(f"{label} is running in {prev.describe()}; wait for it to "
                                   "end (or stop it) before running or resuming it here")
            if not takeover:
                raise SessionOwned(
                    f"{label} was last owned by {prev.describe()}, whose heartbeat stopped; "
                    "if that process is gone (its host rebooted, or it hangs and was stopped), "
                    "take the session over deliberately with takeover=true")
            db.conn.execute(
                "INSERT INTO audit_log (table_name, row_id, action, field, old_value, new_value,"
                " actor, reason, change_id) VALUES ('session_owners', ?, 'update', 'owner', ?, "
                "?, ?, ?, ?)",
                (session_id, json.dumps({"host": prev.host, "pid": prev.pid,
                                         "since": prev.since,
                                         "heartbeat_at": prev.heartbeat_at}),
                 json.dumps({"host": me_host, "pid": me_pid, "since": now}), actor,
                 f"takeover=true: {label} taken over from a stale owner", uuid.uuid4().hex))
        db.conn.execute("INSERT OR REPLACE INTO session_owners (session_id, token, host, pid, "
                        "owner_since, heartbeat_at) VALUES (?, ?, ?, ?, ?, ?)",
                        (session_id, token, me_host, me_pid, now, now))
    return token


def beat(conn, session_id: int, token: str) -> bool:
    """Refresh the heartbeat; False when the session is no longer this token's."""
    cur = conn.execute("UPDATE session_owners SET heartbeat_at = ? WHERE session_id = ? AND "
                       "token = ?", (now_iso(), session_id, token))
    return cur.rowcount == 1


def require_owner(db: StudyDb, session_id: int, token: Optional[str]) -> None:
    """Raise :class:`SessionTakenOver` when ``token`` no longer owns the session (None: the
    caller claimed nothing, as a library user or ``study verify`` may, and is not checked)."""
    if token is None:
        return
    o = owner(db, session_id)
    if o is None or o.token != token:
        by = "nobody" if o is None else o.describe()
        raise SessionTakenOver(f"session {session_id} is no longer this process's: it was "
                               f"taken over by {by}; this process stops (nothing more is "
                               "recorded by it)")


def release(db: StudyDb, session_id: int, token: str) -> None:
    """Give the session up (its owner row removed when it is still this token's)."""
    db.conn.execute("DELETE FROM session_owners WHERE session_id = ? AND token = ?",
                    (session_id, token))
