"""`study verify` as a user runs it: every kind of damage to a trial file, a change made around
the audit log, and a trial whose file was written but whose row was never committed (recovered
by repair=true, in the audit log)."""
import sqlite3
import zipfile
from contextlib import closing

import pytest

from harness_helpers import enroll_and_start, run_session, study_cli
from study.storage import StudyStore


def _verify(root, *extra):
    return study_cli("verify", f"storage.root={root}", "study=v", *extra)


@pytest.fixture
def study(tmp_path):
    root = tmp_path / "studies"
    with StudyStore.open(root, "v") as store:
        _, session = enroll_and_start(store, "P01")
        run_session(store, session.id)
        files = [root / "v" / r["trial_file"] for r in store.trials(session.id)]
    return root, files


def _flip(p):
    b = bytearray(p.read_bytes())
    b[len(b) // 2] ^= 0xFF
    p.write_bytes(bytes(b))


def _truncate(p):
    p.write_bytes(p.read_bytes()[:-100])


def _rezip(p):
    with zipfile.ZipFile(p) as z:
        items = [(i.filename, z.read(i)) for i in z.infolist()]
    with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_STORED) as z:
        for name, data in items:
            z.writestr(name, data)


def test_an_intact_study_passes(study):
    root, _ = study
    r = _verify(root)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "12 recorded file(s)" in r.stdout and "no problems" in r.stdout


@pytest.mark.parametrize("damage, words", [
    (_flip, "differs from the one recorded"), (_truncate, "differs from the one recorded"),
    (_rezip, "differs from the one recorded"), (lambda p: p.unlink(), "missing"),
])
def test_each_kind_of_damage_is_named(study, damage, words):
    root, files = study
    damage(files[3])
    r = _verify(root)
    assert r.returncode == 1, r.stdout + r.stderr
    line = [x for x in r.stdout.splitlines() if "trial_file:" in x]
    assert len(line) == 1 and files[3].name in line[0] and words in line[0], r.stdout


def test_a_change_made_around_the_audit_log_is_found(study):
    root, _ = study
    with closing(sqlite3.connect(root / "v" / "study.sqlite")) as c:
        c.execute("DROP TRIGGER trials_immutable")
        c.execute("UPDATE trials SET completion_time_s = 1.0 WHERE id = 2")
        c.commit()
    r = _verify(root)
    assert r.returncode == 1
    assert "audit: trials row 2: completion_time_s is 1.0; the audit log says" in r.stdout


def _write_without_commit(store):
    """A trial file written and synced for a started attempt whose row was never committed,
    as a process killed between the two leaves it (a real simulated trial)."""
    from study.sim.apparatus import Apparatus
    from study.sim.config import ApparatusConfig, AssistanceConfig
    from study.sim.episode import TrialSpec, run_episode
    from study.sim.operators.config import SyntheticOperatorConfig
    from study.operators import make_operator
    from study.trialfile import write_trial

    spec = store.begin_trial(store.latest_session("P02").id)
    cfg = ApparatusConfig()
    cfg.frames.enabled = False
    ap = Apparatus(cfg)
    try:
        op = make_operator(SyntheticOperatorConfig(), ap, spec.peg_from, spec.peg_to)
        record = run_episode(ap, TrialSpec(spec.trial_id, spec.peg_from, spec.peg_to, spec.seed,
                                           spec.condition),
                             op, AssistanceConfig(mode="none"))
    finally:
        ap.close()
    write_trial(spec.file_path, record)
    return spec, record


def test_repair_records_a_trial_whose_row_was_never_committed(study):
    root, _ = study
    with StudyStore.open(root, "v") as store:
        enroll_and_start(store, "P02")
        spec, record = _write_without_commit(store)
    r = _verify(root)
    assert r.returncode == 1
    assert f"orphan_file: {spec.file_rel}: written for {spec.label()}" in r.stdout
    assert "repair=true records it" in r.stdout
    r = _verify(root, "repair=true", "by=AB")
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"recovered: {spec.label()}" in r.stdout and "no problems" in r.stdout
    with StudyStore.open(root, "v", create=False) as store:
        (row,) = [t for t in store.trials(spec.session_id) if t["trial_file"] == spec.file_rel]
        assert row["outcome"] == record.manifest["outcome"]["kind"]
        assert row["completion_time_s"] == record.manifest["completion_time_s"]
        actors = {e["actor"] for e in store.audit_log("trials", row["id"])}
    assert actors == {"AB (recovery: study verify repair=true)"}


def test_a_file_of_an_attempt_already_recorded_aborted_is_kept_and_reported(study):
    root, _ = study
    with StudyStore.open(root, "v") as store:
        _, session = enroll_and_start(store, "P02")
        spec, _ = _write_without_commit(store)
        store.mark_aborted_in_progress(session.id, "crash")   # a resume came first
    for extra in ((), ("repair=true",)):
        r = _verify(root, *extra)
        assert r.returncode == 1
        assert f"orphan_file: {spec.file_rel}: no row names it" in r.stdout
    assert spec.file_path.exists()
