"""Writing an analysis's files into its folder all at once: they are written into a temporary
folder beside it, then moved in, replacing that analysis's own files and nothing else. A folder
that already holds files is refused unless ``overwrite``.

Staging (a temporary folder or file beside its target) is named after the process that writes it,
``.NAME.stage-HOST-PID-XXXXXXXX`` (HOST: 8 hex digits of the machine's name), so a later run can
tell staging left by a process that was killed (SIGKILL, a power cut) from one still being
written: :func:`remove_stale_stages` removes the first and keeps the second, and
:func:`is_staging` keeps either from being taken for output.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import socket
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from contracts.processes import pid_alive

_STAGE = re.compile(r"^\.(?P<name>.+)\.stage-(?P<host>[0-9a-f]{8})-(?P<pid>[0-9]+)-[a-z0-9_]+$")


def _host() -> str:
    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]


def _prefix(name: str) -> str:
    return f".{name}.stage-{_host()}-{os.getpid()}-"


def is_staging(name: str) -> bool:
    """Whether a file or folder name is staging (of any process, any target)."""
    return _STAGE.match(name) is not None


def new_stage(out_dir: str | Path) -> Path:
    """A new, empty staging folder (0700) beside ``out_dir``, named after this process."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=_prefix(out_dir.name), dir=out_dir.parent))


def new_stage_file(path: str | Path) -> Path:
    """A new, empty staging file (0600) beside ``path``, named after this process."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=_prefix(path.name), dir=path.parent)
    os.close(fd)
    return Path(name)


def remove_stale_stages(folder: str | Path, name: str | None = None) -> list[Path]:
    """Remove the staging in ``folder`` (of the target ``name``, or of any) whose process is gone;
    return what was removed. Staging of a live process, of this one, or written on another
    machine (a shared folder: its process cannot be checked from here) is kept. Nothing in
    staging was ever output, so removing it loses nothing.
    """
    folder = Path(folder)
    removed: list[Path] = []
    try:
        entries = list(folder.iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return removed
    host = _host()
    for entry in entries:
        m = _STAGE.match(entry.name)
        if m is None or (name is not None and m["name"] != name) or m["host"] != host:
            continue
        pid = int(m["pid"])
        if pid == os.getpid() or pid_alive(pid):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            try:
                entry.unlink()
            except FileNotFoundError:
                pass
        removed.append(entry)
    return removed


def holds_output(folder: str | Path, keep: Iterable[str] = ()) -> bool:
    """Whether ``folder`` holds anything but staging and the names in ``keep``."""
    keep = set(keep)
    return any(p.name not in keep and not is_staging(p.name) for p in Path(folder).iterdir())


@contextmanager
def staged_files(out_dir: str | Path, files: Iterable[str], *,
                 overwrite: bool = False) -> Iterator[Path]:
    """A temporary folder to write ``files`` into; when the block ends without an error they
    replace those files in ``out_dir``, and the temporary folder is removed either way.
    Staging that a killed earlier run left beside ``out_dir`` is removed first.

    Parameters
    ----------
    out_dir : path-like
        The analysis's folder (created when missing).
    files : iterable of str
        The names written into the temporary folder and moved in.
    overwrite : bool
        Replace the files of a folder that already holds some.

    Yields
    ------
    Path
        The temporary folder.

    Raises
    ------
    FileExistsError
        ``out_dir`` exists and is not an empty folder, without ``overwrite``.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or holds_output(out_dir)) and not overwrite:
        raise FileExistsError(f"{out_dir} already exists; pass overwrite=true to replace it")
    remove_stale_stages(out_dir.parent, out_dir.name)
    stage = new_stage(out_dir)
    try:
        yield stage
        out_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        for f in files:
            os.replace(stage / f, out_dir / f)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
