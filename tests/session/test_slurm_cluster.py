"""Synthetic participants on a real Slurm cluster: a single-node cluster started for this module
(tests/helpers/slurm_cluster.py), ``study run --multirun hydra/launcher=slurm`` through
hydra-submitit-launcher's real ``sbatch``, and the records it leaves compared with the same
participants run in this process."""
from __future__ import annotations

import pandas as pd
import pytest
from harness_helpers import env, study_cli, study_process
from slurm_cluster import PARTITION, start_cluster

from study.storage import StudyStore

BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
          "{phase:test,condition:placebo,trials:2,tlx:true}]")
SESSION = ("protocol=validity", "apparatus.frames.enabled=false", BLOCKS)
COMPARED = ["participant", "participant_index", "block", "trial", "attempt", "condition",
            "origin", "target", "seed", "outcome", "completion_time_s",
            "orientation_corrections", "drops", "regrasps"]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = start_cluster(tmp_path_factory.mktemp("slurm"))
    try:
        yield c
    finally:
        c.close()


def _records(root, study):
    with StudyStore.open(root, study, create=False) as store:
        trials = store.trials_table()
        tlx = store.tlx_table()
    cols = [c for c in COMPARED if c in trials.columns]
    trials = trials[cols].sort_values(["participant", "block", "trial", "attempt"])
    tlx = tlx[["participant", "block", "wwl"]].sort_values(["participant", "block"])
    return trials.reset_index(drop=True), tlx.reset_index(drop=True)


def test_the_cluster_runs_a_batch_job(cluster, tmp_path):
    assert cluster.run("sinfo", "-h", "-o", "%P %a %T").stdout.split() == [
        f"{PARTITION}*", "up", "idle"]
    out = tmp_path / "job.out"
    r = cluster.run("sbatch", "--wait", "-o", str(out), "--wrap", "echo job $SLURM_JOB_ID")
    assert r.returncode == 0, r.stderr
    assert out.read_text().startswith("job ")


def test_participants_through_sbatch_record_what_they_record_in_process(cluster, tmp_path):
    r = study_process("run", "--multirun", "study=sl", "participant=P01,P02", *SESSION,
                      "hydra/launcher=slurm", f"hydra.launcher.partition={PARTITION}",
                      "hydra.launcher.mem_gb=1", f"hydra.sweep.dir={tmp_path / 'sweep'}",
                      cwd=tmp_path, timeout=300, environ=env(SLURM_CONF=str(cluster.conf)))
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    # the jobs went through Slurm: submitit's folders carry Slurm's job ids, each job's log
    # says it finished, and the queue is empty again
    logs = sorted((tmp_path / "sweep" / ".submitit").glob("*_*/*_log.out"))
    assert len(logs) == 2
    assert all("Job completed successfully" in p.read_text() for p in logs)
    assert cluster.run("squeue", "-h").stdout.strip() == ""
    for pid in ("P01", "P02"):   # the same participants, one after the other, in this process
        ref = study_cli("run", "study=ref", f"participant={pid}", *SESSION, cwd=tmp_path)
        assert ref.returncode == 0, ref.stderr
    root = tmp_path / "studies"
    slurm_trials, slurm_tlx = _records(root, "sl")
    ref_trials, ref_tlx = _records(root, "ref")
    assert len(slurm_trials) == 8 and set(slurm_trials.outcome) == {"success"}
    pd.testing.assert_frame_equal(slurm_trials, ref_trials)
    pd.testing.assert_frame_equal(slurm_tlx, ref_tlx)
