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
kinematics         (N, 14) f64     ``contracts.kinematics`` (tip pos m, lin vel m/s, ang vel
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

A file is read with limits, checked on the archive's directory before anything is decompressed,
so a damaged or crafted file is refused in one line instead of filling memory: it holds
``manifest.json`` and ``NAME.npy`` for the arrays above only (no other member, none twice), stored
or deflated, unencrypted; the manifest inflates to at most :data:`MANIFEST_MAX_BYTES`, the arrays
together to at most :data:`ARRAYS_MAX_BYTES`, and no member to more than :data:`MAX_RATIO` times
its compressed size. Each member is read with a bounded read (at most its declared size + 1, so
a header that understates what inflates is caught too), each ``.npy`` header must describe
exactly the bytes that follow it, and the manifest's ``arrays`` must name the members, from the
arrays above. The writer refuses, before writing, what a reader would refuse.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from contracts.processes import pid_alive
from study.faults import kill_point

SCHEMA = "assistance-study/trial"
SCHEMA_VERSION = 1
SUFFIX = ".trial.zip"


#: Arrays every trial file has; the frame arrays may be empty (F = 0) when frames are off.
REQUIRED_ARRAYS = (
    "t", "kinematics", "labels", "rcm_error", "tip_error", "assist_active", "predicted",
    "frame_t", "frame_labels", "frame_kinematics", "event_t", "event_code", "seg_timings",
    "frame_predicted",
)


#: Arrays a trial file may have besides :data:`REQUIRED_ARRAYS`.
OPTIONAL_ARRAYS = ("frames",)
ALLOWED_ARRAYS = REQUIRED_ARRAYS + OPTIONAL_ARRAYS
MANIFEST = "manifest.json"
#: Every member a trial file may hold.
ALLOWED_MEMBERS = frozenset({MANIFEST, *(f"{name}.npy" for name in ALLOWED_ARRAYS)})

# Limits of a read, checked on the archive's directory before anything is decompressed. Measured
# on a real trial file (``study trial``, 55 s, 224x224 frames at 10 Hz, 13.4 MB): the manifest
# inflates to 3.6 KB; the arrays to 84 MB, 83.5 MB of it frames; the largest member ratio is 87:1
# (seg_timings, all NaN), the frames' 6.4:1.
#: Largest ``manifest.json``, inflated: about 290 times a real one (which grows with the grasp
#: log and segment transitions of a long trial only).
MANIFEST_MAX_BYTES = 1 << 20
#: Largest total of the arrays, inflated: a trial at the task's 240-s timeout with the default
#: frames (224x224 at 10 Hz) holds about 365 MB, so this leaves room for larger frames; the
#: writer refuses a record over it.
ARRAYS_MAX_BYTES = 2 << 30
#: Largest ratio of a member's inflated to compressed size. The writer deflates at levels 0-3
#: (:data:`WRITE_LEVELS`), which cannot exceed 229:1 even on constant bytes (measured: zlib
#: levels 1-3 on 50 MB of zeros); levels 4-9 reach 1029:1 there, what a zip bomb is made of.
MAX_RATIO = 500
#: The deflate levels the writer uses (above 3, constant arrays can exceed :data:`MAX_RATIO`).
WRITE_LEVELS = range(0, 4)
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}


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
    _check_writable(record.arrays, compresslevel)
    checksum = arrays_checksum(record.arrays)
    manifest = dict(record.manifest)
    manifest.update(schema=SCHEMA, schema_version=SCHEMA_VERSION, checksum_sha256=checksum,
                    arrays=sorted(record.arrays))
    _check_manifest_size(path, manifest)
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


def _check_writable(arrays: dict[str, np.ndarray], compresslevel: int) -> None:
    """Refuse, before anything is written, a record that a reader would refuse."""
    if compresslevel not in WRITE_LEVELS:
        raise TrialFileError(f"compresslevel={compresslevel!r}: allowed {WRITE_LEVELS.start}.."
                             f"{WRITE_LEVELS.stop - 1} (higher levels can compress a constant "
                             f"array beyond the {MAX_RATIO}:1 a reader accepts)")
    unknown = sorted(set(arrays) - set(ALLOWED_ARRAYS))
    if unknown:
        raise TrialFileError(f"trial record has arrays a trial file does not hold: "
                             f"{', '.join(map(repr, unknown))}; allowed: "
                             f"{', '.join(ALLOWED_ARRAYS)}")
    # each .npy header takes 128 bytes as np.save writes them; 4 KiB is generous
    total = sum(np.asarray(a).nbytes + 4096 for a in arrays.values())
    if total > ARRAYS_MAX_BYTES:
        raise TrialFileError(f"the trial's arrays hold {total} bytes; a trial file holds at most "
                             f"{ARRAYS_MAX_BYTES} (ARRAYS_MAX_BYTES): record fewer or smaller "
                             "frames (apparatus.frames)")


def _check_manifest_size(path: Path, manifest: dict) -> None:
    size = len(json.dumps(manifest, indent=1, sort_keys=True).encode())
    if size > MANIFEST_MAX_BYTES:
        raise TrialFileError(f"{path}: the manifest takes {size} bytes; a trial file's manifest "
                             f"takes at most {MANIFEST_MAX_BYTES} (MANIFEST_MAX_BYTES)")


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
        if pid == os.getpid() or pid_alive(pid):
            continue
        try:
            tmp.unlink()
            removed.append(tmp)
        except FileNotFoundError:
            pass
    return removed


def read_manifest(path: str | os.PathLike) -> dict[str, Any]:
    """Read only the manifest (cheap: the archive's directory is checked against the limits and
    only ``manifest.json`` is decompressed, with a bounded read)."""
    path = Path(path)
    with _open(path) as zf:
        return _manifest(path, zf, _members(path, zf))


def read_trial(path: str | os.PathLike, *, verify: bool = True,
               skip: tuple[str, ...] = ()) -> TrialRecord:
    """Read a trial file; with ``verify`` the arrays' checksum must match the manifest's.

    ``skip`` names arrays not to load (for example ``("frames",)``); verification needs them all,
    so skipping turns verification off. Every read is checked against the limits of the module
    docstring before anything is decompressed.

    Raises
    ------
    TrialFileError
        Not a trial file, another schema version, over a limit, or corrupt: one line naming the
        file and what is wrong.
    """
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    with _open(path) as zf:
        members = _members(path, zf)
        manifest = _manifest(path, zf, members)
        for name in manifest["arrays"]:
            if name in skip:
                continue
            arrays[name] = _load_array(path, name, _read_member(path, zf, members[f"{name}.npy"]))
    if verify and not skip:
        got, want = arrays_checksum(arrays), str(manifest.get("checksum_sha256"))
        if got != want:
            raise TrialFileError(f"{path}: checksum mismatch (file {got[:12]}..., manifest "
                                 f"{want[:12]}...): the file is corrupt")
    return TrialRecord(manifest=manifest, arrays=arrays)


def _open(path: Path) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise TrialFileError(f"{path} is not a trial file ({exc})") from None


def _short(value: Any) -> str:
    """``repr(value)``, at most about 80 characters (a crafted name may be long)."""
    text = repr(value)
    return text if len(text) <= 82 else text[:80] + "..."


def _members(path: Path, zf: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    """The archive's members by name, checked on its directory alone (nothing is decompressed):
    names, methods, declared sizes and ratios within the limits."""
    members: dict[str, zipfile.ZipInfo] = {}
    for info in zf.infolist():  # names first: a member no trial file holds is named as such
        name = info.filename
        if name not in ALLOWED_MEMBERS:
            raise TrialFileError(
                f"{path} is not a trial file: it holds {_short(name)}; allowed: {MANIFEST} and "
                f"NAME.npy for NAME in {', '.join(ALLOWED_ARRAYS)}")
        if name in members:
            raise TrialFileError(f"{path} is not a trial file: it holds {name!r} twice")
        members[name] = info
    if MANIFEST not in members:
        raise TrialFileError(f"{path} is not a trial file (it holds no {MANIFEST})")
    arrays_total = 0
    for name, info in members.items():
        if info.compress_type not in _METHODS:
            raise TrialFileError(f"{path}: {name} is compressed with ZIP method "
                                 f"{info.compress_type}; allowed: stored (0), deflate (8)")
        if info.flag_bits & 0x1:
            raise TrialFileError(f"{path}: {name} is encrypted; trial files are not")
        limit = MANIFEST_MAX_BYTES if name == MANIFEST else ARRAYS_MAX_BYTES
        if info.file_size > limit:
            raise TrialFileError(f"{path}: {name} inflates to {info.file_size} bytes; allowed at "
                                 f"most {limit} ({'MANIFEST' if name == MANIFEST else 'ARRAYS'}"
                                 "_MAX_BYTES)")
        if info.file_size > MAX_RATIO * max(info.compress_size, 1):
            raise TrialFileError(f"{path}: {name} inflates {info.file_size} bytes from "
                                 f"{info.compress_size}, more than the {MAX_RATIO}:1 allowed "
                                 "(MAX_RATIO)")
        if name != MANIFEST:
            arrays_total += info.file_size
    if arrays_total > ARRAYS_MAX_BYTES:
        raise TrialFileError(f"{path}: its arrays inflate to {arrays_total} bytes; allowed at "
                             f"most {ARRAYS_MAX_BYTES} (ARRAYS_MAX_BYTES)")
    return members


def _read_member(path: Path, zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> bytes:
    """A member's bytes, read with a bounded read: at most its declared size + 1, refused when
    what inflates is not exactly that size (a header is not trusted alone)."""
    try:
        with zf.open(info) as fh:
            data = fh.read(info.file_size + 1)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, RuntimeError,
            NotImplementedError) as exc:
        raise TrialFileError(f"{path}: {info.filename} is unreadable ({exc})") from None
    if len(data) != info.file_size:
        raise TrialFileError(f"{path}: {info.filename} inflates to "
                             f"{'more' if len(data) > info.file_size else 'fewer'} than the "
                             f"{info.file_size} bytes its header declares: the file is corrupt")
    return data


def _manifest(path: Path, zf: zipfile.ZipFile, members: dict[str, zipfile.ZipInfo]
              ) -> dict[str, Any]:
    """The manifest, its schema checked and its ``arrays`` against the members."""
    try:
        manifest = json.loads(_read_member(path, zf, members[MANIFEST]))
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
        raise TrialFileError(f"{path} is not a trial file ({MANIFEST}: "
                             f"{str(exc).splitlines()[0][:100]})") from None
    if not isinstance(manifest, dict):
        raise TrialFileError(f"{path} is not a trial file ({MANIFEST} holds a "
                             f"{type(manifest).__name__}, not an object)")
    _check_schema(path, manifest)
    _check_arrays(path, manifest, members)
    return manifest


def _check_schema(path: Path, manifest: dict) -> None:
    if manifest.get("schema") != SCHEMA:
        raise TrialFileError(f"{path} is not a trial file (schema "
                             f"{_short(manifest.get('schema'))})")
    version = manifest.get("schema_version")
    if version != SCHEMA_VERSION:
        raise TrialFileError(
            f"{path} has trial schema version {_short(version)}; this harness reads "
            f"version {SCHEMA_VERSION} only"
        )


def _check_arrays(path: Path, manifest: dict, members: dict[str, zipfile.ZipInfo]) -> None:
    """The manifest's ``arrays``: names from :data:`ALLOWED_ARRAYS`, each once, the required ones
    all, each with its ``.npy`` member, and no member it does not list."""
    names = manifest.get("arrays")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise TrialFileError(f"{path}: the manifest's arrays must be a list of array names")
    bad = [n for n in names if n not in ALLOWED_ARRAYS]
    if bad:
        raise TrialFileError(f"{path}: the manifest's arrays name {_short(bad[0])}; allowed: "
                             f"{', '.join(ALLOWED_ARRAYS)}")
    if len(set(names)) != len(names):
        raise TrialFileError(f"{path}: the manifest's arrays name an array twice")
    missing = [n for n in REQUIRED_ARRAYS if n not in names]
    if missing:
        raise TrialFileError(f"{path}: the manifest's arrays lack {', '.join(missing)}")
    absent = [n for n in names if f"{n}.npy" not in members]
    if absent:
        raise TrialFileError(f"{path}: the manifest lists {absent[0]!r} but the file holds no "
                             f"{absent[0]}.npy")
    unlisted = sorted(set(members) - {MANIFEST} - {f"{n}.npy" for n in names})
    if unlisted:
        raise TrialFileError(f"{path}: it holds {unlisted[0]}, which its manifest's arrays do "
                             "not list")


def _load_array(path: Path, name: str, raw: bytes) -> np.ndarray:
    """An array from its ``.npy`` bytes, whose header must describe exactly the bytes that
    follow it (no object dtype, no pickle)."""
    from numpy.lib import format as npy

    fh = io.BytesIO(raw)
    try:
        version = npy.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = npy.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = npy.read_array_header_2_0(fh)
        else:
            raise ValueError(f"npy format version {version}")
        if dtype.hasobject:
            raise ValueError("an object dtype")
        expected = fh.tell() + int(np.prod(shape, dtype=object)) * dtype.itemsize
        if expected != len(raw):
            raise ValueError(f"its header declares {shape} {dtype}, {expected} bytes with the "
                             f"header, and it holds {len(raw)}")
        return np.load(io.BytesIO(raw), allow_pickle=False)
    except (ValueError, TypeError, SyntaxError, OverflowError, EOFError) as exc:
        why = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise TrialFileError(f"{path}: array {name!r} is unreadable ({why})") from None


def file_sha256(path: str | os.PathLike) -> str:
    """Checksum of the whole file, as the study database stores it."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
