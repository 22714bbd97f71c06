"""The closed-loop measures stored when a trial ends are what the report shows: the same rows as
computing them from the trial files; trials stored without them, or with another tolerance, are
computed from their files."""
import numpy as np
import pandas as pd
import pytest
from harness_helpers import enroll_and_start, make_record

from contracts.outcomes import SUCCESS
from study.closed_loop import stored_measures, study_closed_loop
from study.sim.activations import ClosedLoopMeasures
from study.storage import StudyStore
from study.trialfile import write_and_verify


def _streams(rec, rng, n_frames):
    """True segments stepping through the task, a prediction that lags and errs, and frames."""
    a = rec.arrays
    n = len(a["t"])
    labels = np.minimum(np.arange(n) * 9 // n, 8).astype(np.int16)
    lag = rng.integers(0, 6)
    pred = np.r_[np.full(lag, -1), labels[:n - lag]].astype(np.int16)
    pred[rng.random(n) < 0.05] = rng.integers(0, 9)
    a["labels"], a["predicted"] = labels, pred
    idx = np.linspace(0, n - 1, n_frames).astype(int)
    a["frame_t"], a["frame_labels"] = a["t"][idx], labels[idx]
    a["frame_kinematics"] = a["kinematics"][idx]
    a["frame_predicted"] = pred[idx] if rng.random() < 0.8 else np.full(n_frames, -1, np.int16)
    a["seg_timings"] = np.where((a["frame_predicted"] >= 0)[:, None],
                                rng.random((n_frames, 4)) * 1e-3, np.nan)


@pytest.fixture()
def study(tmp_path):
    store = StudyStore.open(tmp_path / "studies", "cl")
    _, session = enroll_and_start(store, "S01")
    rng = np.random.default_rng(3)
    k = 0
    while (spec := store.begin_trial(session.id)) is not None:
        rec = make_record(spec, n=400)
        _streams(rec, rng, 40)
        written = write_and_verify(spec.file_path, rec)
        # every other trial as if recorded before the measures were stored with it
        metrics = {} if k % 2 else {"closed_loop": ClosedLoopMeasures.of(rec.arrays, 1.0)
                                    .to_json()}
        store.commit_trial(spec, SUCCESS, completion_time_s=30.0, trial_file=spec.file_rel,
                           file_sha256=written.file_sha256, metrics=metrics)
        k += 1
    yield store
    store.close()


def test_stored_measures_give_the_report_the_rows_of_the_files(study):
    trials = study.trials_table()
    stored = stored_measures(study)
    assert 0 < len(stored) < len(trials)
    for tol in (1.0, 0.5):
        want, want_lat, _ = study_closed_loop(study.folder, trials, tolerance_s=tol)
        got, got_lat, _ = study_closed_loop(study.folder, trials, tolerance_s=tol, stored=stored)
        assert len(want) == (trials.condition == "assisted").sum()
        assert want.accuracy.isna().any() and want.activation_delay_s.notna().any()
        pd.testing.assert_frame_equal(got, want)
        pd.testing.assert_frame_equal(got_lat, want_lat)
    # the stored values are what is read at their own tolerance
    f = next(x for x in stored if x in set(trials.trial_file[trials.condition == "assisted"]))
    marked = {**stored, f: {**stored[f], "activations": 12345}}
    got, _, _ = study_closed_loop(study.folder, trials, tolerance_s=1.0, stored=marked)
    assert (got.activations == 12345).sum() == 1
    got, _, _ = study_closed_loop(study.folder, trials, tolerance_s=0.5, stored=marked)
    assert not (got.activations == 12345).any()


def test_stored_measures_round_trip_through_json():
    a = {"labels": np.array([0, 0, 1, 1, 2]), "predicted": np.array([-1, 0, 0, 1, 1]),
         "t": np.arange(5) * 0.1, "frame_labels": np.zeros(0, np.int16),
         "frame_predicted": np.zeros(0, np.int16)}
    m = ClosedLoopMeasures.of(a, 0.5)
    assert np.isnan(m.accuracy) and m.to_json()["accuracy"] is None
    back = ClosedLoopMeasures.from_json(m.to_json())
    assert back.row().keys() == m.row().keys() and back.tolerance_s == 0.5
    assert all(x == y or (np.isnan(x) and np.isnan(y))
               for x, y in zip(back.row().values(), m.row().values()))


def test_a_changed_or_missing_trial_file_is_left_out_and_named(study):
    trials = study.trials_table()
    stored = stored_measures(study)
    assisted = trials[trials.condition == "assisted"].trial_file.tolist()
    flipped, gone = study.folder / assisted[0], study.folder / assisted[1]
    b = bytearray(flipped.read_bytes())
    b[len(b) // 2] ^= 0xFF
    flipped.write_bytes(bytes(b))
    gone.unlink()
    cl, _, left_out = study_closed_loop(study.folder, trials, tolerance_s=1.0, stored=stored)
    assert len(cl) == len(assisted) - 2
    reasons = dict(zip(left_out.trial_file, left_out.reason))
    assert reasons == {assisted[0]: "its SHA-256 differs from the one recorded when it was "
                                    "committed (changed)", assisted[1]: "missing"}
