"""The trial file: one per trial, versioned, self-describing.

A trial file is a ZIP archive (extension ``.trial.zip``) holding ``manifest.json`` and one ``.npy``
entry per array. The manifest carries the schema version, trial id, seed, pegs, condition, the label
vocabulary, rates, units, outcome, completion time and a SHA-256 checksum over the arrays, so a
reader needs neither :mod:`study` nor the config that made it.

Arrays (``N`` kinematic samples at ``rates.kinematics_hz``, ``F`` frames at ``rates.frames_hz``):

=================  ==============  =====================================================
name               shape, dtype    meaning
=================  ==============  =====================================================
t                  (N,) float64    simulated time of each kinematic sample, s
kinematics         (N, 14) f64     ``KINEMATIC_FIELDS`` (tip pos m, lin vel m/s, ang vel
                                   rad/s, orientation quaternion wxyz, gripper angle rad)
labels             (N,) int16      ground-truth segment id per kinematic sample
rcm_error          (N,) float64    distance of the shaft from the trocar point, m
tip_error          (N,) float64    distance of the tip from its commanded position, m
assist_active      (N,) int8       1 where the assistance overrode the orientation
predicted          (N,) int16      segment that drove the assistance (-1: none)
frame_t            (F,) float64    time of each frame, s
frames             (F, H, W, 3) u8 endoscope frames (absent with apparatus.frames.enabled=false;
                                   the other frame arrays are kept whenever frames were rendered)
frame_labels       (F,) int16      ground-truth segment at each frame
frame_kinematics   (F, 14) f64     kinematic sample at each frame
event_t            (E,) float64    time of each event, s
event_code         (E,) int16      index into manifest ``event_names``
seg_timings        (F, 4) float64  per-module segmenter seconds (features, standardization,
                                   prediction, delivery); NaN where no segmenter read the frame
frame_predicted    (F,) int16      the online segmenter's prediction at each frame (-1: none)
=================  ==============  =====================================================

A file is written to a temporary name in the same folder, flushed and ``fsync``-ed, read back,
linked into place and the folder synced, so a reader sees either no file or a complete one; the
SHA-256 of the whole file is taken over the bytes written (:func:`write_and_verify`). An existing
file is never overwritten.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from study.faults import kill_point

SCHEMA = "assistance-study/trial"
SCHEMA_VERSION = 1
SUFFIX = ".trial.zip"

KINEMATIC_FIELDS: tuple[str, ...] = (
    "tip_x", "tip_y", "tip_z",
    "vel_x", "vel_y", "vel_z",
    "angvel_x", "angvel_y", "angvel_z",
    "quat_w", "quat_x", "quat_y", "quat_z",
    "grip",
)
KINEMATIC_UNITS: tuple[str, ...] = ("m",) * 3 + ("m/s",) * 3 + ("rad/s",) * 3 + ("1",) * 4 + ("rad",)

#: Arrays every trial file has; the frame arrays may be empty (F = 0) when frames are off.
REQUIRED_ARRAYS = (
    "t", "kinematics", "labels", "rcm_error", "tip_error", "assist_active", "predicted",
    "frame_t", "frame_labels", "frame_kinematics", "event_t", "event_code", "seg_timings",
    "frame_predicted",
)


class TrialFileError(ValueError):
    """A file that is not a trial file, is from another schema version, or is corrupt."""


@dataclass
class TrialRecord:
    """A trial file in memory: the manifest (plain JSON data) and its arrays."""

    manifest: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def frames(self) -> Optional[np.ndarray]:
        return self.arrays.get("frames")

    @property
    def segments(self) -> list[str]:
        return list(self.manifest["vocabulary"]["segments"])


def arrays_checksum(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over the arrays in name order: name, dtype, shape and bytes of each."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(a.dtype.str.encode())
        h.update(repr(a.shape).encode())
        if a.size:
            h.update(memoryview(a).cast("B"))
    return h.hexdigest()


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def link_into_place(tmp: Path, path: Path) -> None:
    """Publish a written and synced ``tmp`` as ``path``: a hard link, which fails if ``path``
    appeared meanwhile (a file is never overwritten), then the temporary name is removed and the
    folder synced, so the new name survives a power loss."""
    try:
        os.link(tmp, path)
        kill_point("trial_file_linked")
    finally:
        os.unlink(tmp)
    fsync_dir(path.parent)


@dataclass(frozen=True)
class WrittenTrial:
    """A trial file as written: where, the SHA-256 of the whole file (what the study database
    stores), the arrays' checksum (the manifest's) and the manifest as written."""

    path: Path
    file_sha256: str
    arrays_sha256: str
    manifest: dict[str, Any]


def write_and_verify(path: str | os.PathLike, record, *, compresslevel: int = 1
                     ) -> WrittenTrial:
    """Write a trial file atomically and durably, hash it and verify it before it appears.

    The archive is built in memory and its SHA-256 taken over exactly those bytes; they go to a
    temporary name in the same folder, are flushed and ``fsync``-ed, re-opened as a trial file
    (schema and checksum checked), then linked into place and the folder synced. A reader sees
    either no file or a complete, verified one; an existing file is never overwritten.

    Parameters
    ----------
    path : path-like
        The file to create; its name ends with :data:`SUFFIX`.
    record : TrialRecord or study.sim.result.TrialResult
        Anything with ``manifest`` (plain JSON data) and ``arrays`` (at least
        :data:`REQUIRED_ARRAYS`).
    compresslevel : int
        Deflate level of the archive's entries.

    Returns
    -------
    WrittenTrial

    Raises
    ------
    TrialFileError
        A wrong file name, missing arrays, or a written file that does not read back.
    FileExistsError
        ``path`` exists (data written by the harness is never replaced).
    """
    path = Path(path)
    if not path.name.endswith(SUFFIX):
        raise TrialFileError(f"trial file name {path.name!r} must end with {SUFFIX!r}")
    if path.exists():
        raise FileExistsError(f"trial file {path} already exists; refusing to overwrite it")
    missing = [a for a in REQUIRED_ARRAYS if a not in record.arrays]
    if missing:
        raise TrialFileError(f"trial record lacks arrays: {', '.join(missing)}")
    checksum = arrays_checksum(record.arrays)
    manifest = dict(record.manifest)
    manifest.update(schema=SCHEMA, schema_version=SCHEMA_VERSION, checksum_sha256=checksum,
                    arrays=sorted(record.arrays))
    data = _archive(manifest, record.arrays, compresslevel)
    sha = hashlib.sha256(data).hexdigest()
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    # a trial is a record about a person: readable by its owner only
    with os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    try:
        if read_manifest(tmp).get("checksum_sha256") != checksum:
            raise TrialFileError(f"{path}: the manifest written does not read back")
    except TrialFileError:
        tmp.unlink()
        raise
    kill_point("trial_file_written")
    link_into_place(tmp, path)
    kill_point("trial_folder_synced")
    return WrittenTrial(path=path, file_sha256=sha, arrays_sha256=checksum, manifest=manifest)


def _archive(manifest: dict, arrays: dict[str, np.ndarray], compresslevel: int) -> memoryview:
    """The trial file's bytes: ``manifest.json`` and one ``.npy`` entry per array."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED,
                         compresslevel=compresslevel) as zf:
        zf.writestr("manifest.json", json.dumps(manifest, indent=1, sort_keys=True))
        for name, arr in arrays.items():
            buf = io.BytesIO()
            np.save(buf, np.ascontiguousarray(arr), allow_pickle=False)
            zf.writestr(f"{name}.npy", buf.getvalue())
    return out.getbuffer()


def write_trial(path: str | os.PathLike, record, *, compresslevel: int = 1) -> str:
    """Write ``record`` to ``path`` atomically and durably (:func:`write_and_verify`); return
    the arrays' checksum.

    Parameters
    ----------
    path : path-like
        The file to create (never overwritten).
    record : TrialRecord or study.sim.result.TrialResult
        The manifest and arrays; a :class:`TrialRecord`'s manifest becomes the one written
        (schema, version, checksum and array names added).
    compresslevel : int
        Deflate level of the archive's entries.

    Returns
    -------
    str
        The SHA-256 of the arrays (:func:`arrays_checksum`), as the manifest holds it.
    """
    written = write_and_verify(path, record, compresslevel=compresslevel)
    if isinstance(record, TrialRecord):
        record.manifest = written.manifest
    return written.arrays_sha256


def remove_stale_partial_writes(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporary files (``.NAME.trial.zip.PID.tmp``) that a writer killed mid-write
    left under ``folder``, when that process is gone; return what was removed. Nothing they
    hold was ever referenced by a record (a trial file is linked into place before its row is
    committed), so removing them loses nothing."""
    removed = []
    for tmp in Path(folder).rglob(f".*{SUFFIX}.*.tmp"):
        try:
            pid = int(tmp.name.rsplit(".", 2)[-2])
        except ValueError:
            continue
        if pid == os.getpid() or _alive(pid):
            continue
        try:
            tmp.unlink()
            removed.append(tmp)
        except FileNotFoundError:
            pass
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_manifest(path: str | os.PathLike) -> dict[str, Any]:
    """Read only the manifest (cheap: frames are not decompressed)."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            manifest = json.loads(zf.read("manifest.json"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError) as exc:
        raise TrialFileError(f"{path} is not a trial file ({exc})") from None
    _check_schema(path, manifest)
    return manifest


def _check_schema(path: Path, manifest: dict) -> None:
    if manifest.get("schema") != SCHEMA:
        raise TrialFileError(f"{path} is not a trial file (schema {manifest.get('schema')!r})")
    version = manifest.get("schema_version")
    if version != SCHEMA_VERSION:
        raise TrialFileError(
            f"{path} has trial schema version {version!r}; this harness reads version "
            f"{SCHEMA_VERSION} only"
        )


def read_trial(path: str | os.PathLike, *, verify: bool = True,
               skip: tuple[str, ...] = ()) -> TrialRecord:
    """Read a trial file; with ``verify`` the arrays' checksum must match the manifest's.

    ``skip`` names arrays not to load (for example ``("frames",)``); verification needs them all,
    so skipping turns verification off.
    """
    path = Path(path)
    manifest = read_manifest(path)
    arrays: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as zf:
        for name in manifest["arrays"]:
            if name in skip:
                continue
            try:
                arrays[name] = np.load(io.BytesIO(zf.read(f"{name}.npy")), allow_pickle=False)
            except (KeyError, ValueError, zipfile.BadZipFile) as exc:
                raise TrialFileError(f"{path}: array {name!r} is unreadable ({exc})") from None
    if verify and not skip:
        got = arrays_checksum(arrays)
        if got != manifest["checksum_sha256"]:
            raise TrialFileError(f"{path}: checksum mismatch (file {got[:12]}..., manifest "
                                 f"{manifest['checksum_sha256'][:12]}...): the file is corrupt")
    return TrialRecord(manifest=manifest, arrays=arrays)


def file_sha256(path: str | os.PathLike) -> str:
    """Checksum of the whole file, as the study database stores it."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
