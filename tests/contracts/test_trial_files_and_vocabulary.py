"""The shared contracts: label vocabulary, outcomes, trial files."""
import json
import zipfile

import numpy as np
import pytest

from contracts import labels
from contracts.outcomes import Outcome
from study.trialfile import (
    REQUIRED_ARRAYS, TrialFileError, TrialRecord, read_manifest, read_trial, write_trial,
)


def _record():
    arrays = {name: np.arange(6, dtype=np.float64) for name in REQUIRED_ARRAYS}
    arrays["frames"] = np.zeros((2, 4, 4, 3), np.uint8)
    arrays["event_t"] = np.zeros(0)
    return TrialRecord(manifest={"trial_id": "x", "vocabulary": labels.vocabulary()},
                       arrays=arrays)


def test_vocabulary_is_the_seed_task():
    assert len(labels.SEGMENTS) == 9 and len(labels.TRANSITIONS) == 8
    assert labels.SEGMENT_ID["reach_left"] == 0 and labels.SEGMENT_ID["place_left"] == 8
    # a drop goes back to the reach segment of its half
    assert labels.REACH_FOR[3] == 0 and labels.REACH_FOR[8] == 5
    v = labels.vocabulary()
    assert v["segments"] == list(labels.SEGMENTS)
    json.dumps(v)


def test_outcomes_validate():
    assert Outcome("success", "completed").is_success
    assert not Outcome("failed", "timeout").is_success
    with pytest.raises(ValueError, match="not one of"):
        Outcome("won", "x")
    with pytest.raises(ValueError):
        Outcome("success", "timeout")
    with pytest.raises(ValueError):
        Outcome("failed", "")


def test_trial_file_round_trip(tmp_path):
    rec = _record()
    p = tmp_path / "a.trial.zip"
    checksum = write_trial(p, rec)
    back = read_trial(p)
    assert back.manifest["checksum_sha256"] == checksum
    assert back.manifest["schema_version"] == 1
    for k, v in rec.arrays.items():
        np.testing.assert_array_equal(back.arrays[k], v)
    assert back.segments == list(labels.SEGMENTS)
    # no temporary files left behind
    assert [f.name for f in tmp_path.iterdir()] == ["a.trial.zip"]


def test_trial_file_never_overwritten(tmp_path):
    p = tmp_path / "a.trial.zip"
    write_trial(p, _record())
    before = p.read_bytes()
    with pytest.raises(FileExistsError):
        write_trial(p, _record())
    assert p.read_bytes() == before


def test_corrupt_and_foreign_files_are_refused(tmp_path):
    p = tmp_path / "a.trial.zip"
    write_trial(p, _record())
    # tamper with one array: checksum mismatch
    q = tmp_path / "b.trial.zip"
    with zipfile.ZipFile(p) as zin, zipfile.ZipFile(q, "w") as zout:
        for item in zin.namelist():
            data = zin.read(item)
            if item == "labels.npy":
                data = data[:-1] + bytes([data[-1] ^ 1])
            zout.writestr(item, data)
    with pytest.raises(TrialFileError, match="checksum"):
        read_trial(q)
    # a newer schema version is refused, not misread
    r = tmp_path / "c.trial.zip"
    with zipfile.ZipFile(p) as zin, zipfile.ZipFile(r, "w") as zout:
        for item in zin.namelist():
            data = zin.read(item)
            if item == "manifest.json":
                m = json.loads(data)
                m["schema_version"] = 99
                data = json.dumps(m).encode()
            zout.writestr(item, data)
    with pytest.raises(TrialFileError, match="version 99"):
        read_manifest(r)
    junk = tmp_path / "d.trial.zip"
    junk.write_text("not a zip")
    with pytest.raises(TrialFileError, match="not a trial file"):
        read_trial(junk)


def test_partial_writes_of_dead_writers_are_removed_and_live_ones_kept(tmp_path):
    """A writer killed mid-write leaves ``.NAME.trial.zip.PID.tmp``; resume removes it when that
    process is gone, never a file a live process is still writing, and never a trial file."""
    import os
    import subprocess
    import sys

    from study.trialfile import remove_stale_partial_writes

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    folder = tmp_path / "trials" / "P01"
    folder.mkdir(parents=True)
    stale = folder / f".s01-b01-t01-a1.trial.zip.{dead.pid}.tmp"
    live = folder / f".s01-b01-t02-a1.trial.zip.{os.getppid()}.tmp"
    kept = folder / "s01-b01-t01-a1.trial.zip"
    for f in (stale, live, kept):
        f.write_bytes(b"partial")
    assert remove_stale_partial_writes(tmp_path / "trials") == [stale]
    assert not stale.exists() and live.exists() and kept.exists()


def test_the_per_trial_metrics_are_one_list():
    """The measures computed at trial end, the trials table's metric columns, the import's
    optional columns and the codebook all follow contracts.metrics."""
    import dataclasses

    from analysis.codebook import TRIALS
    from analysis.schema import TRIAL_OPTIONAL_COLUMNS
    from contracts.metrics import SECONDARY_OUTCOMES, TRIAL_METRICS
    from study.sim.measures import TrialMeasures
    from study.storage.tables import TRIAL_METRIC_COLUMNS

    assert set(TRIAL_METRICS) <= {f.name for f in dataclasses.fields(TrialMeasures)}
    assert TRIAL_METRIC_COLUMNS == tuple(TRIAL_METRICS)
    assert tuple(TRIAL_OPTIONAL_COLUMNS) == SECONDARY_OUTCOMES
    units = {c.name: c.unit for c in TRIALS}
    assert {m: units[m] for m in TRIAL_METRICS} == TRIAL_METRICS
