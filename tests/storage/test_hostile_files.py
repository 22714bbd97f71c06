"""Hostile and damaged files are refused in one line, cheaply, and left as they are: a trial file
that inflates far beyond its size or holds a member no trial file has, a segmenter model file whose
pickle would run code, and a study database file that is empty, not SQLite, another application's
or a study database whose tables are gone."""
from __future__ import annotations

import hashlib
import io
import json
import re
import sqlite3
import time
import tracemalloc
import zipfile
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest

from harness_helpers import enroll_and_start, make_record, run_session, study_cli

MB = 1 << 20


# ------------------------------------------------------------------------------------------------
# Trial files are read with limits
# ------------------------------------------------------------------------------------------------
def _real_trial(tmp_path: Path, frames: int = 4) -> Path:
    """A trial file as the harness writes one (write_trial of a valid record)."""
    from study.trialfile import write_trial

    class Spec:  # what make_record reads of a planned attempt
        seed, peg_from, peg_to, condition = 7, 0, 1, "none"

        @staticmethod
        def label():
            return "P01-s01-b01-t01-a1"

    path = tmp_path / "real.trial.zip"
    write_trial(path, make_record(Spec(), frames=frames))
    return path


def _rewrite(src: Path, dst: Path, *, pad: int = 0, extra: dict | None = None,
             manifest_changes: dict | None = None) -> Path:
    """``src`` copied to ``dst`` with its arrays as they are, its manifest changed and padded
    with a JSON string of ``pad`` bytes (deflated at level 9, streamed: nothing that size is
    held in memory here) and ``extra`` members added."""
    with zipfile.ZipFile(src) as z:
        manifest = json.loads(z.read("manifest.json"))
        members = [(i.filename, z.read(i)) for i in z.infolist() if i.filename != "manifest.json"]
    manifest.update(manifest_changes or {})
    head = json.dumps(manifest)[:-1]
    with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        with z.open("manifest.json", "w", force_zip64=True) as fh:
            fh.write(head.encode())
            if pad:
                fh.write(b', "pad": "')
                chunk = b"a" * MB
                for start in range(0, pad, MB):
                    fh.write(chunk[:pad - start])
                fh.write(b'"')
            fh.write(b"}")
        for name, data in members:
            z.writestr(name, data, compresslevel=1)
        for name, data in (extra or {}).items():
            z.writestr(name, data)
    return dst


def _peak_and_seconds(fn):
    """(what ``fn`` raised, peak Python allocation in bytes, seconds)."""
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        fn()
    except Exception as exc:  # noqa: BLE001 - returned for the test to check
        raised = exc
    else:
        raised = None
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return raised, peak, seconds


def test_a_manifest_bomb_with_an_extra_member_is_refused_by_name_without_inflating(tmp_path):
    """The issue's file: a valid trial whose manifest is padded to inflate 80 MB from well under
    1 MB, with a member no trial file holds. Refused naming the member, in well under a second,
    allocating a small fraction of the inflated size (the harness before this accepted it)."""
    from study.storage.verification import check_trial_file
    from study.trialfile import TrialFileError, read_manifest, read_trial

    bomb = _rewrite(_real_trial(tmp_path), tmp_path / "bomb.trial.zip", pad=80 * MB,
                    extra={"payload.bin": b"\0" * 64})
    assert bomb.stat().st_size < MB
    for read in (read_manifest, read_trial):
        raised, peak, seconds = _peak_and_seconds(lambda: read(bomb))
        assert isinstance(raised, TrialFileError), raised
        msg = str(raised)
        assert "'payload.bin'" in msg and str(bomb) in msg and "allowed: manifest.json" in msg
        assert "\n" not in msg
        assert peak < 4 * MB, peak
        assert seconds < 1.0, seconds
    raised, peak, _ = _peak_and_seconds(lambda: check_trial_file(bomb, None))
    assert raised is None and peak < 4 * MB, (raised, peak)
    assert "payload.bin" in check_trial_file(bomb, None)


def test_a_manifest_bomb_alone_is_refused_for_its_size(tmp_path):
    from study.trialfile import MANIFEST_MAX_BYTES, TrialFileError, read_trial

    bomb = _rewrite(_real_trial(tmp_path), tmp_path / "bomb.trial.zip", pad=80 * MB)
    raised, peak, seconds = _peak_and_seconds(lambda: read_trial(bomb))
    assert isinstance(raised, TrialFileError), raised
    assert "manifest.json inflates to" in str(raised)
    assert f"at most {MANIFEST_MAX_BYTES}" in str(raised)
    assert peak < 4 * MB and seconds < 1.0, (peak, seconds)


def test_an_array_bomb_is_refused_for_its_ratio(tmp_path):
    """An array member deflated at level 9 from constant bytes (1029:1): within the size
    limits, beyond any ratio the writer produces."""
    from study.trialfile import MAX_RATIO, TrialFileError, read_trial

    src = _real_trial(tmp_path, frames=0)
    buf = io.BytesIO()
    np.save(buf, np.zeros(40 * MB, np.uint8))
    with zipfile.ZipFile(src) as z:
        manifest = json.loads(z.read("manifest.json"))
        members = {i.filename: z.read(i) for i in z.infolist()}
    manifest["arrays"] = sorted([*manifest["arrays"], "frames"])
    members["manifest.json"] = json.dumps(manifest).encode()
    members["frames.npy"] = buf.getvalue()
    del buf
    bomb = tmp_path / "frames_bomb.trial.zip"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        for name, data in members.items():
            z.writestr(name, data)
    del members
    raised, peak, _ = _peak_and_seconds(lambda: read_trial(bomb))
    assert isinstance(raised, TrialFileError), raised
    assert "frames.npy" in str(raised) and f"{MAX_RATIO}:1" in str(raised)
    assert peak < 4 * MB, peak


def test_a_header_that_understates_what_inflates_is_caught(tmp_path):
    """The sizes in the archive's directory are not trusted alone: a member declaring 2000 bytes
    that inflates to 1 MB is read 2001 bytes at most and refused."""
    from study.trialfile import TrialFileError, read_manifest

    src = _rewrite(_real_trial(tmp_path), tmp_path / "big.trial.zip", pad=MB // 2)
    data = bytearray(src.read_bytes())
    cd = data.index(b"PK\x01\x02")                        # the first directory entry
    assert data[cd + 46:cd + 46 + 13] == b"manifest.json"
    data[cd + 24:cd + 28] = (2000).to_bytes(4, "little")  # its uncompressed size
    lying = tmp_path / "lying.trial.zip"
    lying.write_bytes(bytes(data))
    with zipfile.ZipFile(lying) as z:
        assert z.getinfo("manifest.json").file_size == 2000
    raised, peak, _ = _peak_and_seconds(lambda: read_manifest(lying))
    assert isinstance(raised, TrialFileError), raised
    assert "manifest.json" in str(raised) and "\n" not in str(raised)
    assert peak < MB // 4, peak


def test_an_extra_member_alone_is_refused_naming_it(tmp_path):
    from study.trialfile import TrialFileError, read_manifest, read_trial

    path = _real_trial(tmp_path)
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("notes.txt", "hello")
    for read in (read_manifest, read_trial):
        with pytest.raises(TrialFileError, match=r"it holds 'notes\.txt'; allowed: "
                                                 r"manifest\.json and NAME\.npy for NAME in t, "):
            read(path)


@pytest.mark.parametrize("arrays, words", [
    (lambda a: [*a, "secrets"], "the manifest's arrays name 'secrets'; allowed: t, kinematics"),
    (lambda a: [n for n in a if n != "frames"], "holds frames.npy, which its manifest's arrays "
                                                "do not list"),
    (lambda a: [n for n in a if n != "labels"], "the manifest's arrays lack labels"),
    (lambda a: "t", "must be a list of array names"),
])
def test_a_manifest_whose_arrays_name_anything_not_allowed_is_refused(tmp_path, arrays, words):
    from study.trialfile import TrialFileError, read_manifest

    src = _real_trial(tmp_path)
    with zipfile.ZipFile(src) as z:
        names = json.loads(z.read("manifest.json"))["arrays"]
    path = _rewrite(src, tmp_path / "named.trial.zip", manifest_changes={"arrays": arrays(names)})
    with pytest.raises(TrialFileError, match="^" + re.escape(str(path))) as e:
        read_manifest(path)
    assert words in str(e.value)


def test_real_trial_files_still_read_and_stay_within_the_limits(tmp_path):
    """A trial file as the harness writes it reads back; the most compressible one it can write
    (constant 224x224 frames, every constant array) stays well under MAX_RATIO."""
    from study.trialfile import MAX_RATIO, TrialFileError, read_manifest, read_trial, write_trial

    path = _real_trial(tmp_path, frames=6)
    rec = read_trial(path)
    assert rec.frames.shape == (6, 64, 64, 3)
    assert read_manifest(path)["arrays"] == sorted(rec.arrays)

    class Spec:
        seed, peg_from, peg_to, condition = 1, 0, 1, "none"

        @staticmethod
        def label():
            return "P01-s01-b01-t02-a1"

    still = make_record(Spec(), n=12000, frames=0)
    f = 100
    still.arrays.update(frames=np.zeros((f, 224, 224, 3), np.uint8), frame_t=np.zeros(f),
                        frame_labels=np.zeros(f, np.int16), frame_kinematics=np.zeros((f, 14)),
                        seg_timings=np.full((f, 4), np.nan),
                        frame_predicted=-np.ones(f, np.int16))
    still.arrays["kinematics"] = np.zeros((12000, 14))
    constant = tmp_path / "constant.trial.zip"
    write_trial(constant, still)
    with zipfile.ZipFile(constant) as z:
        worst = max(i.file_size / i.compress_size for i in z.infolist())
    assert worst < MAX_RATIO / 2, worst
    assert read_trial(constant).frames.shape == (f, 224, 224, 3)
    with pytest.raises(TrialFileError, match="compresslevel=9: allowed 0..3"):
        write_trial(tmp_path / "level9.trial.zip", still, compresslevel=9)
    with pytest.raises(TrialFileError, match="arrays a trial file does not hold: 'notes'"):
        write_trial(tmp_path / "notes.trial.zip",
                    type(still)(manifest=dict(still.manifest),
                                arrays={**still.arrays, "notes": np.zeros(1)}))


def test_verify_repair_does_not_record_a_bomb(tmp_path):
    """The issue's path: a bomb where an unrecorded attempt's file belongs is not recovered by
    ``study verify repair=true`` (it was, and every later verify then took gigabytes)."""
    from harness_helpers import fake_result
    from study.sim.spec import TrialSpec as Episode
    from study.storage import StudyStore
    from study.trialfile import write_trial

    root = tmp_path / "studies"
    with StudyStore.open(root, "v") as store:
        _, session = enroll_and_start(store, "P01")
        spec = store.begin_trial(session.id)
        # the attempt's own file, as a process killed before the commit leaves it, then bombed
        real = tmp_path / "planned.trial.zip"
        write_trial(real, fake_result(Episode(spec.trial_id, spec.peg_from, spec.peg_to,
                                              spec.seed, spec.condition)))
        spec.file_path.parent.mkdir(parents=True, exist_ok=True)
        _rewrite(real, spec.file_path, pad=80 * MB, extra={"payload.bin": b"x"})
    before = hashlib.sha256(spec.file_path.read_bytes()).hexdigest()
    r = study_cli("verify", f"storage.root={root}", "study=v", "repair=true")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "recovered:" not in r.stdout and "Traceback" not in r.stderr, r.stdout + r.stderr
    assert hashlib.sha256(spec.file_path.read_bytes()).hexdigest() == before
    with StudyStore.open(root, "v", create=False) as store:
        assert store.trials(session.id) == []


# ------------------------------------------------------------------------------------------------
# The segmenter model file is loaded without unpickling arbitrary objects
# ------------------------------------------------------------------------------------------------
class _RunsCode:
    """Unpickling this creates the marker file: what an attacker's model file would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture(scope="module")
def small_model():
    """A kinematics-only Segmenter fitted on tiny synthetic demonstrations (well under a
    second)."""
    import torch

    from segmenter.config import (ClusteringConfig, DecoderConfig, SegmenterConfig,
                                  VisualConfig)
    from segmenter.data import Demonstration
    from segmenter.model import Segmenter
    from segmenter.synthetic import SEGMENTS, make_demonstrations

    torch.set_num_threads(1)
    demos = [Demonstration(d.name, None, d.kinematics, d.labels, d.t)
             for d in make_demonstrations(4, seed=3, image_size=16, frame_hz=5.0,
                                          duration_scale=0.5)]
    cfg = SegmenterConfig(preset="tiny", visual=VisualConfig(enabled=False),
                          clustering=ClusteringConfig(flat_k_max=6, max_iter=40),
                          decoder=DecoderConfig())
    return Segmenter(cfg, method="kinematic_only").fit(demos[:3], list(SEGMENTS)), demos


def _hostile_files(tmp_path: Path, good: Path, marker: Path) -> dict[str, Path]:
    import pickle

    import torch

    header = torch.load(good, weights_only=True)
    out = {}
    # the format before this: a valid header whose payload is a pickle (loaded with pickle)
    v1 = {**header, "format_version": 1, "payload": pickle.dumps(_RunsCode(marker))}
    torch.save(v1, out.setdefault("v1 pickle payload", tmp_path / "v1.pt"))
    # the object itself inside the saved dict (torch.save pickles it)
    torch.save({**header, "payload": _RunsCode(marker)},
               out.setdefault("object in the file", tmp_path / "object.pt"))
    # a pickle's bytes where the tagged payload belongs
    torch.save({**header, "payload": pickle.dumps(_RunsCode(marker))},
               out.setdefault("pickle bytes as payload", tmp_path / "bytes.pt"))
    # the tagged payload naming a class no model holds
    torch.save({**header, "payload": {"~": "object", "class": "subprocess.Popen", "id": 0,
                                      "state": {"~": "dict", "items": [["args", "true"]]}}},
               out.setdefault("a class not allowed", tmp_path / "class.pt"))
    # a plain torch.save of the malicious object, no header at all
    torch.save(_RunsCode(marker), out.setdefault("no header", tmp_path / "plain.pt"))
    return out


def test_a_model_file_whose_pickle_would_run_code_is_refused_and_nothing_runs(tmp_path,
                                                                               small_model):
    from segmenter.errors import ModelFileError
    from segmenter.model_file import load_model, read_header, save_model

    model, _ = small_model
    good = save_model(model, tmp_path / "good.pt")
    marker = tmp_path / "ran.txt"
    for what, path in _hostile_files(tmp_path, good, marker).items():
        for load in (load_model, read_header):
            if load is read_header and what in ("pickle bytes as payload",
                                                "a class not allowed"):
                continue   # the header of these is valid; only the payload is hostile
            with pytest.raises(ModelFileError) as e:
                load(path)
            msg = str(e.value)
            assert str(path) in msg and "\n" not in msg, (what, msg)
            assert not marker.exists(), f"{what}: the file's code ran"
    with pytest.raises(ModelFileError, match="format version 1, whose model is a Python "
                                             r"pickle; it is not loaded .*refit it"):
        load_model(tmp_path / "v1.pt")
    with pytest.raises(ModelFileError, match="the class 'subprocess.Popen'"):
        load_model(tmp_path / "class.pt")


def test_a_fitted_model_still_loads_from_plain_data(tmp_path, small_model):
    """What save_model writes is plain data and tensors (torch.load with weights_only and
    nothing allowlisted reads it), and it loads back predicting the same."""
    import torch

    from segmenter.model_file import load_model, save_model

    model, demos = small_model
    path = save_model(model, tmp_path / "segmenter.pt")
    raw = torch.load(path, weights_only=True)
    assert raw["payload"]["~"] == "object"
    loaded = load_model(path, expected=model.cfg)
    for a, b in zip(model.predict(demos[3:]), loaded.predict(demos[3:])):
        assert np.array_equal(a, b)
    assert loaded.file_header_["fingerprint"] == model.fingerprint_


# ------------------------------------------------------------------------------------------------
# A verb never creates a schema in an existing study folder
# ------------------------------------------------------------------------------------------------
def _zero_bytes(path: Path) -> None:
    path.write_bytes(b"")


def _garbage(path: Path) -> None:
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 8192, np.uint8).tobytes())


def _foreign(path: Path) -> None:
    with closing(sqlite3.connect(path)) as c:
        c.execute("CREATE TABLE notes (id INTEGER PRIMARY KEY, text TEXT)")
        c.execute("INSERT INTO notes (text) VALUES ('not a study')")
        c.commit()


def _foreign_wal(path: Path) -> None:
    c = sqlite3.connect(path)
    c.execute("PRAGMA journal_mode = WAL")
    c.execute("CREATE TABLE notes (x)")
    c.commit()
    c.close()


def _tables_dropped(path: Path) -> None:
    from study.storage import StudyStore

    with StudyStore.open(path.parent.parent, path.parent.name) as store:
        _, session = enroll_and_start(store, "P01")
        run_session(store, session.id)
    c = sqlite3.connect(path)
    for (name,) in c.execute("SELECT name FROM sqlite_master WHERE type = 'table' AND "
                             "name NOT LIKE 'sqlite_%'").fetchall():
        c.execute(f"DROP TABLE {name}")
    c.commit()
    c.close()


def _one_table_dropped(path: Path) -> None:
    from study.storage import StudyStore

    with StudyStore.open(path.parent.parent, path.parent.name):
        pass
    c = sqlite3.connect(path)
    c.execute("DROP TABLE trials")
    c.commit()
    c.close()


def _snapshot(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


DAMAGE = {"zero bytes": (_zero_bytes, "holds no study records"),
          "garbage": (_garbage, "is not a SQLite database"),
          "foreign SQLite": (_foreign, "is not a study database (SQLite application_id 0"),
          "foreign SQLite, WAL": (_foreign_wal, "is not a study database"),
          "tables dropped": (_tables_dropped, "is a damaged study database: its table(s) "
                                              "schema_version, study"),
          "one table dropped": (_one_table_dropped, "its table(s) trials are missing")}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_verify_and_status_refuse_a_damaged_database_untouched(tmp_path, damage):
    make, words = DAMAGE[damage]
    root = tmp_path / "studies"
    folder = root / "S"
    folder.mkdir(parents=True)
    db = folder / "study.sqlite"
    make(db)
    before = _snapshot(folder)
    for verb in ("verify", "status"):
        r = study_cli(verb, f"storage.root={root}", "study=S", cwd=tmp_path)
        assert r.returncode != 0, (verb, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"study {verb}: error: {db}"), r.stderr
        assert words in lines[0], lines[0]
        assert _snapshot(folder) == before, f"study {verb} changed the study folder"


@pytest.mark.parametrize("damage", [d for d in DAMAGE if d != "zero bytes"])
def test_a_session_refuses_a_damaged_database_untouched(tmp_path, damage):
    """`study run` (create=True) refuses them as well: only an empty file is treated as new."""
    from study.storage import StorageError, StudyStore

    make, words = DAMAGE[damage]
    folder = tmp_path / "studies" / "S"
    folder.mkdir(parents=True)
    make(folder / "study.sqlite")
    before = _snapshot(folder)
    with pytest.raises(StorageError, match=re.escape(words)):
        StudyStore.open(tmp_path / "studies", "S", create=True)
    assert _snapshot(folder) == before


@pytest.mark.parametrize("empty", ["zero bytes", "header only"])
def test_an_empty_database_alone_is_a_new_study_but_not_beside_trial_files(tmp_path, empty):
    """A first `study run` killed between creating the database file and committing its schema
    leaves an empty file (zero bytes, or the header page WAL mode writes): alone in its folder it
    is a new study, so the run can be repeated; beside trial files it is refused untouched."""
    from study.storage import StorageError, StudyStore

    root = tmp_path / "studies"
    for study, with_trials in (("fresh", False), ("orphaned", True)):
        folder = root / study
        folder.mkdir(parents=True)
        db = folder / "study.sqlite"
        db.write_bytes(b"")
        if empty == "header only":
            c = sqlite3.connect(db)
            assert c.execute("PRAGMA journal_mode = WAL").fetchone()[0] == "wal"
            c.close()
            assert db.stat().st_size > 0
        if with_trials:
            (folder / "trials" / "P01").mkdir(parents=True)
            _real_trial(folder / "trials" / "P01")
        before = _snapshot(folder)
        with pytest.raises(StorageError, match="holds no study records"):
            StudyStore.open(root, study, create=False)
        assert _snapshot(folder) == before
        if with_trials:
            with pytest.raises(StorageError, match="holds trial files"):
                StudyStore.open(root, study, create=True)
            assert _snapshot(folder) == before
        else:
            with StudyStore.open(root, study, create=True) as store:
                assert store.participants() == [] and store.integrity_check() == "ok"


def test_a_study_whose_records_are_still_in_its_wal_opens(tmp_path):
    """A first session killed after its first commits, before any checkpoint: the database
    file is SQLite's header page alone and the records are in the ``-wal`` file. That is a
    study, read as SQLite reads it, not an empty file."""
    import shutil

    from study.storage import StudyStore

    with StudyStore.open(tmp_path / "a", "S") as store:
        enroll_and_start(store, "P01")
        copy = tmp_path / "b" / "S"
        copy.mkdir(parents=True)
        for f in (store.folder).glob("study.sqlite*"):   # as the killed process left them
            shutil.copy(f, copy / f.name)
    with open(copy / "study.sqlite", "rb") as fh:
        assert fh.read(100)[68:72] == bytes(4)          # no application_id in the file yet
    assert (copy / "study.sqlite-wal").stat().st_size > 0
    for create in (False, True):
        with StudyStore.open(tmp_path / "b", "S", create=create) as store:
            assert [p.code for p in store.participants()] == ["P01"]
            assert len(store.sessions()) == 1
