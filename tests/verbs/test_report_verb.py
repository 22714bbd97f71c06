"""``study report`` on a real study (SQLite records, trial files) whose sessions stored their
protocol and whose segmenter was never evaluated: the methods give the stored protocol, the live
latency is captioned as the study's own assisted trials, the exported counts are integers."""
from __future__ import annotations

import json
import shutil
from dataclasses import asdict

import numpy as np
import pandas as pd

from harness_helpers import make_record, study_cli

from contracts.outcomes import SUCCESS
from study.config import load_protocol
from study.protocol import make_plan, plan_rng
from study.storage import StudyStore
from study.trialfile import write_and_verify


def _segmenter_streams(rec, rng, n_frames=30):
    """A segmenter that read every frame, with per-module timings, lagging the true segments."""
    a = rec.arrays
    n = len(a["t"])
    labels = np.minimum(np.arange(n) * 9 // n, 8).astype(np.int16)
    a["labels"], a["predicted"] = labels, np.r_[np.full(3, -1), labels[:-3]].astype(np.int16)
    idx = np.linspace(0, n - 1, n_frames).astype(int)
    a["frame_t"], a["frame_labels"], a["frame_kinematics"] = (a["t"][idx], labels[idx],
                                                              a["kinematics"][idx])
    a["frame_predicted"] = labels[idx]
    a["seg_timings"] = rng.random((n_frames, 4)) * 1e-3


def test_study_report_of_a_study_with_a_stored_protocol_and_no_evaluation(tmp_path):
    protocol = load_protocol("seed")
    rng = np.random.default_rng(0)
    with StudyStore.open(tmp_path / "studies", "rv") as store:
        for i, code in enumerate(("S01", "S02")):
            p = store.enroll_participant(code, synthetic=True, fields=protocol.participant_fields,
                                         metadata={})
            plan = make_plan(protocol, p.index, plan_rng(0, p.index), participant=code,
                             study_seed=0)
            session = store.start_session(code, plan, config={"protocol": asdict(protocol)})
            while (spec := store.begin_trial(session.id)) is not None:
                rec = make_record(spec, n=300)
                _segmenter_streams(rec, rng)
                written = write_and_verify(spec.file_path, rec)
                store.commit_trial(spec, SUCCESS, completion_time_s=float(40 + rng.normal(0, 3)),
                                   trial_file=spec.file_rel, file_sha256=written.file_sha256,
                                   metrics={"drops": int(rng.integers(0, 2)), "regrasps": 1})
    r = study_cli("report", f"storage.root={tmp_path / 'studies'}", "study=rv",
                  f"out={tmp_path / 'rep'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    if shutil.which("chromium"):       # the report prints itself (analysis.print_pdf)
        assert (tmp_path / "rep" / "report.pdf").stat().st_size > 10_000
        assert "report.pdf" in json.loads((tmp_path / "rep" / "manifest.json").read_text())["files"]
    else:
        assert "report.pdf not written: Chromium is not installed" in r.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    methods = md[md.index("## Methods"): md.index("## Results in brief")]
    assert "the protocol `seed` (4 blocks" in methods and "(AB/BA)" in methods
    assert ("2 familiarisation blocks of 3 trials, one per condition (unassisted and assisted)"
            in methods)
    assert "streaming held-out demonstrations" not in md
    assert "Online time per frame by module (ms), in the study's own assisted trials" in md
    trials = pd.read_csv(tmp_path / "rep" / "data" / "trials.csv")
    assert trials.drops.dtype == np.int64 and trials.regrasps.dtype == np.int64
    per_trial = pd.read_csv(tmp_path / "rep" / "data" / "closed_loop_per_trial.csv")
    assert per_trial.frames_read.dtype == np.int64 and (per_trial.frames_read == 30).all()
