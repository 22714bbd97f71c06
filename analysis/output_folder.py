"""Writing an analysis's files into its folder all at once: they are written into a temporary
folder beside it, then moved in, replacing that analysis's own files and nothing else. A folder
that already holds files is refused unless ``overwrite``."""
from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator


@contextmanager
def staged_files(out_dir: str | Path, files: Iterable[str], *,
                 overwrite: bool = False) -> Iterator[Path]:
    """A temporary folder to write ``files`` into; when the block ends without an error they
    replace those files in ``out_dir``, and the temporary folder is removed either way.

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
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())) and not overwrite:
        raise FileExistsError(f"{out_dir} already exists; pass overwrite=true to replace it")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        yield stage
        out_dir.mkdir(parents=True, exist_ok=True)
        for f in files:
            os.replace(stage / f, out_dir / f)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
