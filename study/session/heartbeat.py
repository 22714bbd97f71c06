"""The heartbeat of a session's owner: a daemon thread with its own database connection that
refreshes ``session_owners.heartbeat_at`` every few seconds while ``study run`` works on the
session (``study.storage.ownership``). It stops with the process, so a crashed owner's heartbeat
goes stale by itself."""
from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

from study.storage.database import connect
from study.storage.ownership import HEARTBEAT_S, beat


class Heartbeat:
    """Refresh a session's heartbeat until :meth:`stop` (a context manager).

    Parameters
    ----------
    db_path : Path
        The study database.
    session_id : int
    token : str
        The owner's token (``study.storage.ownership.claim``).
    interval_s : float
        Seconds between heartbeats.
    """

    def __init__(self, db_path: Path, session_id: int, token: str, *,
                 interval_s: float = HEARTBEAT_S) -> None:
        self.db_path, self.session_id, self.token = Path(db_path), session_id, token
        self.interval_s = interval_s
        self.lost = False   # the session was claimed by another process
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="session-heartbeat",
                                        daemon=True)

    def start(self) -> "Heartbeat":
        self._thread.start()
        return self

    def _run(self) -> None:
        try:   # registered as this process's connection (study.storage.database)
            conn = connect(self.db_path, 30.0)
        except Exception:   # sqlite3.Error, a read-only folder: the owner check still holds
            return
        try:
            while not self._stop.wait(self.interval_s):
                try:
                    if not beat(conn, self.session_id, self.token):
                        self.lost = True
                        return
                except sqlite3.Error:
                    continue   # a busy or full disk: the next beat tries again
        finally:
            conn.close()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def __enter__(self) -> "Heartbeat":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
