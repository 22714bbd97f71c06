"""The typed trial result: its manifest is the trial file's, a written file reads back as the same
result, the file's SHA-256 is the one its writer returned, and its measures are computed from it."""
import numpy as np
import pytest

from study.sim.measures import trial_measures
from study.sim.result import FILE_KEYS, TrialResult, read_result
from study.trialfile import file_sha256, read_trial, write_and_verify


def test_a_written_result_reads_back_as_itself(run_trial, tmp_path):
    res = run_trial(1, 2, seed=5, mode="assist", source="oracle")
    assert isinstance(res, TrialResult)
    written = write_and_verify(tmp_path / "r.trial.zip", res)
    assert written.file_sha256 == file_sha256(written.path)
    rec = read_trial(written.path)
    assert rec.manifest == written.manifest
    assert {k: v for k, v in rec.manifest.items() if k not in FILE_KEYS} == res.manifest
    back = read_result(written.path)
    assert back.manifest == res.manifest
    assert back.outcome == res.outcome and back.completion_time_s == res.completion_time_s
    for k, v in res.arrays.items():
        np.testing.assert_array_equal(back.arrays[k], v)
    assert back.events() == res.events() and any(n == "first_motion" for _, n in res.events())


def test_measures_of_a_trial(run_trial):
    res = run_trial(1, 2, seed=5, mode="assist", source="oracle")
    m = trial_measures(res, tolerance_s=0.5)
    assert m.drops == res.drops and m.rcm_error_max_mm == pytest.approx(
        1000 * res.rcm_error_max_m)
    assert 0 < m.assist_fraction < 1 and m.path_length_m > 0.05
    assert m.closed_loop.tolerance_s == 0.5 and m.closed_loop.activations >= 4
    d = m.to_dict()
    assert d["closed_loop"]["accuracy"] is None      # no online segmenter read a frame
    assert set(d) >= {"orientation_corrections", "regrasps", "grasp_orientation_error_rad",
                      "duration_s"}
