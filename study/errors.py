"""Errors a user can cause. The CLI prints them as one line and exits with status 2; anything
else is a bug and keeps its traceback."""
from contracts.errors import ConfigError


class UserError(Exception):
    """Bad input from a user (a missing model, a finished participant, a bad form entry)."""


USER_ERRORS = (UserError, ConfigError, FileExistsError)


#: Exit status of a command stopped by its environment (disk full, read-only folder, a corrupt
#: database or file): not the user's input, not a bug.
EXIT_ENVIRONMENT = 1

_ERRNO_ADVICE = {
    "ENOSPC": "the disk is full: free space, then run the command again",
    "EDQUOT": "the disk quota is used up: free space, then run the command again",
    "EFBIG": "a file-size limit stopped the write (ulimit -f): raise it, then run again",
    "EROFS": "the file system is read-only: use a writable storage.root or out=",
    "EACCES": "permission denied: use a folder you can write to",
    "EPERM": "the operation is not permitted (an immutable file or folder?)",
    "EIO": "an input/output error of the disk",
}


_SQLITE_ADVICE = (
    ("disk is full", "free space, then run the command again (resume=true for a session)"),
    ("disk I/O error", "the disk, or a file-size limit (ulimit -f), refused a write"),
    ("readonly database", "the folder or file is not writable"),
    ("unable to open", "the folder is missing or not writable"),
    ("malformed", "the database is damaged: restore it from a copy of the study folder; 'study "
                  "verify' names what is damaged"),
    ("not a database", "the file is not a study database, or damaged beyond reading"),
)


def environment_error(exc: BaseException) -> "str | None":
    """One line for an error of the machine rather than of the input or the code: a full disk,
    a read-only or immutable folder, a file-size limit, a full or malformed SQLite database, a
    corrupt trial file. None for anything else (a bug keeps its traceback)."""
    import errno
    import sqlite3

    from study.trialfile import TrialFileError

    if isinstance(exc, OSError) and exc.errno is not None:
        name = errno.errorcode.get(exc.errno, "")
        if name in _ERRNO_ADVICE:
            where = exc.filename or "a file"
            return f"cannot write {where}: {exc.strerror}; {_ERRNO_ADVICE[name]}"
    if isinstance(exc, sqlite3.Error):
        msg = str(exc)
        for key, advice in _SQLITE_ADVICE:
            if key in msg:
                return (f"the study database (study.sqlite in the study's folder): {msg}; "
                        f"{advice}; nothing committed was changed")
    if isinstance(exc, TrialFileError):
        return f"{exc}; run 'study verify' to check the study's files"
    return None
