"""Records about people: study folders readable by their owner only, pseudonyms on every way in,
no formula text accepted where a field has a known form, and CSV exports safe to open in a
spreadsheet (Parquet keeps the exact value)."""
import os
import stat
from contextlib import closing

import pandas as pd
import pytest

from harness_helpers import study_cli
from study.errors import UserError
from study.storage import StudyStore
from study.verbs.export import neutralise_formulas

FORMULAS = ["=cmd|' /C calc'!A0", "+HYPERLINK(\"http://x\",\"y\")", "@SUM(1+1)", "-2+3"]


def _mode(p):
    return stat.S_IMODE(os.stat(p).st_mode)


def test_a_new_study_is_readable_by_its_owner_only(tmp_path):
    store = StudyStore.open(tmp_path / "studies", "priv")
    try:
        store.enroll_participant("P01", synthetic=True)
        assert _mode(tmp_path / "studies" / "priv") == 0o700
        for f in (tmp_path / "studies" / "priv").glob("study.sqlite*"):
            assert _mode(f) == 0o600, f
    finally:
        store.close()


def test_trial_files_are_readable_by_their_owner_only(tmp_path):
    from harness_helpers import enroll_and_start, run_trial

    with StudyStore.open(tmp_path / "studies", "priv") as store:
        _, session = enroll_and_start(store, "P01")
        spec = store.begin_trial(session.id)
        run_trial(store, spec)
    assert _mode(spec.file_path) == 0o600
    assert _mode(spec.file_path.parent) == 0o700


def test_a_name_with_a_number_is_not_a_pseudonym(tmp_path):
    store = StudyStore.open(tmp_path / "studies", "priv")
    try:
        with pytest.raises(UserError, match="'JaneDoe1' is not a valid pseudonymous ID"):
            store.enroll_participant("JaneDoe1", synthetic=True)
    finally:
        store.close()


@pytest.mark.parametrize("who", ["=HYPERLINK(\"http://x\")", "@SUM(1)", "+1", " AB"])
def test_formula_text_is_refused_for_who_entered_a_form(tmp_path, who):
    r = study_cli("tlx", f"storage.root={tmp_path}", "study=s", "participant=P01", "block=3",
                  f"file={tmp_path / 'sheet.yaml'}", f"entered_by='{who}'")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "entered_by=" in r.stderr and "initials or a short name" in r.stderr


def test_csv_cells_that_would_run_as_formulas_are_neutralised():
    df = pd.DataFrame({"reason": FORMULAS + ["completed"], "n": [1, -2, 3, 4, 5]})
    out = neutralise_formulas(df)
    assert out.reason.tolist() == ["'" + f for f in FORMULAS] + ["completed"]
    assert out.n.tolist() == [1, -2, 3, 4, 5] and df.reason.tolist()[0] == FORMULAS[0]


def test_an_imported_formula_is_exported_safely_to_csv_and_exactly_to_parquet(tmp_path):
    from harness_helpers import enroll_and_start, run_session

    root = tmp_path / "lab"
    with StudyStore.open(root, "ext") as store:
        _, session = enroll_and_start(store, "S01")
        run_session(store, session.id)
    out = tmp_path / "export"
    assert study_cli("export", f"storage.root={root}", "study=ext", f"out={out}").returncode == 0
    t = pd.read_csv(out / "trials.csv", keep_default_na=False, na_values=[""])
    t.loc[0, ["outcome", "reason", "completion_time_s"]] = ["aborted", FORMULAS[0], None]
    t.to_csv(tmp_path / "t.csv", index=False)
    here = tmp_path / "here"
    r = study_cli("import", f"storage.root={here}", "study=ext", f"trials={tmp_path / 't.csv'}")
    assert r.returncode == 0, r.stderr
    out2 = tmp_path / "export2"
    assert study_cli("export", f"storage.root={here}", "study=ext", f"out={out2}").returncode == 0
    csv = pd.read_csv(out2 / "trials.csv", keep_default_na=False, na_values=[""])
    assert csv.reason.iloc[0] == "'" + FORMULAS[0]
    assert pd.read_parquet(out2 / "trials.parquet").reason.iloc[0] == FORMULAS[0]


def test_a_checkpoint_puts_committed_records_into_the_database_file(tmp_path):
    """WAL mode keeps commits in study.sqlite-wal until a checkpoint (the runner makes one after
    every block and at the end of the session): a copy of the database file alone then holds
    them."""
    import shutil
    import sqlite3

    from harness_helpers import enroll_and_start, run_trial

    folder = tmp_path / "studies" / "wal"
    store = StudyStore.open(tmp_path / "studies", "wal")
    try:
        _, session = enroll_and_start(store, "P01")
        for _ in range(3):
            run_trial(store, store.begin_trial(session.id))

        def trials_in_file_alone():
            copy = tmp_path / "copy.sqlite"
            shutil.copyfile(folder / "study.sqlite", copy)
            with closing(sqlite3.connect(copy)) as c:
                try:
                    return c.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
                except sqlite3.DatabaseError:
                    return 0

        assert trials_in_file_alone() == 0        # everything still in the -wal file
        store.checkpoint()
        assert trials_in_file_alone() == 3
    finally:
        store.close()
