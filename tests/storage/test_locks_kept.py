"""SQLite's locks stay with a process that holds a study open: opening the same study again in
that process (the heartbeat's connection, a nested open) reads no bytes of the database file
outside SQLite, since closing such a file descriptor drops every POSIX lock the process holds on
the file. Without them another process, closing its own connection, takes itself for the last
one, checkpoints and deletes the ``-wal`` under the first process's feet, and the database then
reads as malformed (what SIGKILL-and-resume tests met, intermittently)."""
import subprocess
import sys
import textwrap

from study.storage import StudyStore
from study.storage.database import has_open_connection

OTHER_PROCESS = textwrap.dedent("""
    import sqlite3, sys
    c = sqlite3.connect(sys.argv[1], isolation_level=None)
    c.execute("SELECT COUNT(*) FROM trials").fetchone()
    c.close()   # the last connection checkpoints and deletes the -wal, if no other holds a lock
""")


def test_a_second_open_in_the_same_process_keeps_the_first_ones_locks(tmp_path):
    with StudyStore.open(tmp_path, "s", create=True) as first:
        db = first.db.path
        wal = db.with_name(db.name + "-wal")
        assert has_open_connection(db) and wal.exists()
        with StudyStore.open(tmp_path, "s", create=False):   # e.g. a check inside a session
            pass
        subprocess.run([sys.executable, "-c", OTHER_PROCESS, str(db)], check=True, timeout=60)
        assert wal.exists()                 # the other process saw this one's lock
        assert first.integrity_check() == "ok"
    assert not has_open_connection(db)
