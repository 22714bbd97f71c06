"""The per-trial measures come from the recording (kinematics, assistance flag, labels, events),
the same for every operator: the synthetic operator's own counters agree with them over real
synthetic trials, and a scripted operator that turns the tool with the tip still records the
orientation corrections a file read back recomputes."""
import numpy as np
import pytest

from contracts.interfaces import Command
from study.sim.config import AssistanceConfig
from study.sim.episode import TrialSpec, run_episode
from study.sim.measures import (CORRECTION_MIN_DEG, MEASURES_VERSION, orientation_corrections,
                                trial_measures)
from study.sim.operators import make_operator
from study.sim.operators.config import SyntheticOperatorConfig
from study.sim.result import read_result
from study.trialfile import write_and_verify


def _synthetic(apparatus, seed, skill=1.0, mode="none"):
    o, t = seed % 3, (2 * seed) % 3
    op = make_operator(SyntheticOperatorConfig(skill=skill), apparatus, o, t)
    return run_episode(apparatus, TrialSpec(f"m{seed}", o, t, seed, mode, seed % 4), op,
                       AssistanceConfig(mode=mode, source="oracle"))


def _extra_attempts(res) -> int:
    """Grasp attempts beyond the first of each half of the task that had one."""
    from study.sim.measures import _half

    halves = [_half(res, t) for t, n in res.events() if n in ("grasp", "grasp_failed")]
    return len(halves) - len(set(halves))


def test_the_synthetic_operators_counters_agree_with_the_recording(apparatus):
    """Cross-check (the counters are the operator's bookkeeping, never a measure): per trial,
    orientation corrections within 2 + 25 % of the counter, all trials together within 20 % (the
    recording also counts a movement whose orientation drifted 10 deg, which the operator did
    not mean as a correction);
    grasp attempts beyond a half's first within 1 of regrasps + replacements (a trial that times
    out may end between the operator's count and its next attempt); drops and grasp failures
    equal the apparatus's."""
    trials = [_synthetic(apparatus, s) for s in (0, 2, 4)] + [_synthetic(apparatus, 1, 0.5)]
    counted = found = 0
    for res in trials:
        m = trial_measures(res)
        s = res.operator_stats
        assert abs(m.orientation_corrections - s["orientation_corrections"]) <= \
            2 + 0.25 * s["orientation_corrections"], (res.trial_id, m, s)
        counted += s["orientation_corrections"]
        found += m.orientation_corrections
        assert abs(_extra_attempts(res) - s["regrasps"] - s["replacements"]) <= 1
        assert m.drops == res.drops and m.grasp_failures == res.grasp_failures
        assert m.regrasps <= _extra_attempts(res)
        assert 0 < m.idle_time_s < res.duration_s and m.path_length_m > 0.3
        assert m.measures_version == MEASURES_VERSION == m.to_dict()["measures_version"]
    assert counted > 0 and abs(found - counted) <= 0.2 * counted
    assert any(trial_measures(r).grasp_failures for r in trials)


class _Turner:
    """A keyboard-like operator: holds the tip still and turns the tool in three pulses (one
    key held for 0.6 s at 1 rad/s, about 34 deg each), pausing 1 s between them."""

    wants_frames = False

    def reset(self, trial_index, rng):
        self.t0 = None

    def act(self, p):
        if self.t0 is None:
            self.t0 = p.t
        s = p.t - self.t0
        k, phase = divmod(s, 1.6)
        w = np.zeros(3)
        if k < 3 and 0.2 <= phase < 0.8:
            w[[2, 0, 1][int(k)]] = 1.0 if k != 1 else -1.0
        return Command(np.zeros(3), w, p.grip)


def test_an_operator_turning_the_tool_records_orientation_corrections(apparatus, tmp_path,
                                                                       monkeypatch):
    monkeypatch.setattr(apparatus.cfg.task, "timeout_s", 6.0)
    res = run_episode(apparatus, TrialSpec("turn", 0, 0, 0, "none", 0), _Turner(),
                      AssistanceConfig(mode="none", source="oracle"))
    assert res.operator_stats == {} or "orientation_corrections" not in res.operator_stats
    m = trial_measures(res)
    assert m.orientation_corrections == 3 > 0
    assert m.path_length_m < 0.01 and m.regrasps == m.drops == m.grasp_failures == 0
    assert m.idle_time_s > 2.0   # the pauses and the end, tip and jaws still
    back = read_result(write_and_verify(tmp_path / "turn.trial.zip", res).path)
    again = trial_measures(back)
    assert again.orientation_corrections == orientation_corrections(back) == 3
    assert again.to_dict() == m.to_dict()
    assert CORRECTION_MIN_DEG < 34


def test_assistance_driven_rotation_is_not_an_orientation_correction(apparatus, tmp_path,
                                                                    monkeypatch):
    monkeypatch.setattr(apparatus.cfg.task, "timeout_s", 6.0)
    res = run_episode(apparatus, TrialSpec("turn", 0, 0, 0, "none", 0), _Turner(),
                      AssistanceConfig(mode="none", source="oracle"))
    arrays = dict(res.arrays)
    arrays["assist_active"] = np.ones_like(arrays["assist_active"])
    from dataclasses import replace

    assert orientation_corrections(replace(res, arrays=arrays)) == 0


def test_trials_recorded_before_the_measures_are_recomputed_on_read(apparatus, tmp_path,
                                                                    monkeypatch):
    """A stored row without measures_version has its measures recomputed from its trial file
    (study.measures_read, what report and export read); a row with it is read as stored."""
    from harness_helpers import enroll_and_start

    from contracts.outcomes import SUCCESS
    from study.measures_read import trials_table
    from study.storage import StudyStore

    monkeypatch.setattr(apparatus.cfg.task, "timeout_s", 6.0)
    res = run_episode(apparatus, TrialSpec("turn", 0, 0, 0, "none", 0), _Turner(),
                      AssistanceConfig(mode="none", source="oracle"))
    store = StudyStore.open(tmp_path / "studies", "old")
    try:
        _, session = enroll_and_start(store, "S01")
        old = {"orientation_corrections": 0, "regrasps": 0, "drops": 0, "grasp_failures": 0,
               "path_length_m": 0.0}
        new = dict(trial_measures(res).to_dict(), orientation_corrections=7)
        for metrics in (old, new):
            spec = store.begin_trial(session.id)
            written = write_and_verify(spec.file_path, res)
            store.commit_trial(spec, SUCCESS, completion_time_s=5.0, trial_file=spec.file_rel,
                               file_sha256=written.file_sha256, metrics=metrics)
        stored = store.trials_table()
        read = trials_table(store)
    finally:
        store.close()
    assert list(stored.orientation_corrections) == [0, 7]
    assert list(read.orientation_corrections) == [3, 7]
    assert read.idle_time_s.iloc[0] == pytest.approx(trial_measures(res).idle_time_s)
    assert str(read.orientation_corrections.dtype) == str(stored.orientation_corrections.dtype)
