"""``study import``: tidy tables of a study run elsewhere, validated all-or-nothing, recorded so
that report, status and export work on them, and export -> import round-trips a study unchanged."""
from __future__ import annotations

import sqlite3

import pandas as pd
import pytest

from harness_helpers import enroll_and_start, run_session, study_cli
from study.storage import StudyStore
from study.storage.store import StorageError
from study.tlx import model_form


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A study of two synthetic participants (12 trials each, model TLX after the test blocks)
    recorded by the harness and exported as CSV and Parquet (once per module: tests never write
    into it)."""
    tmp_path = tmp_path_factory.mktemp("lab")
    root = tmp_path / "lab"
    with StudyStore.open(root, "ext") as store:
        for code in ("S01", "S02"):
            _, session = enroll_and_start(store, code)
            run_session(store, session.id)
            for b in session.plan["blocks"]:
                if b["tlx"]:
                    model_form(store, session.id, b["block"])
            store.finish_session(session.id)
    out = tmp_path / "export"
    r = study_cli("export", f"storage.root={root}", "study=ext", f"out={out}")
    assert r.returncode == 0, r.stderr
    return root, out


def _import(root, *args):
    return study_cli("import", f"storage.root={root}", "study=ext", *args)


def test_export_then_import_round_trips_a_study_unchanged(exported, tmp_path):
    lab, out = exported
    here = tmp_path / "here"
    r = _import(here, f"trials={out / 'trials.csv'}", f"tlx={out / 'tlx.csv'}",
                f"participants={out / 'participants.csv'}", f"trial_files={lab / 'ext'}")
    assert r.returncode == 0, r.stderr
    assert "24 trial row(s), 4 NASA-TLX form(s), 2 participant row(s), 24 trial file(s)" \
        in r.stdout
    again = tmp_path / "again"
    r = study_cli("export", f"storage.root={here}", "study=ext", f"out={again}")
    assert r.returncode == 0, r.stderr
    for name in ("trials", "tlx", "participants"):
        assert (again / f"{name}.csv").read_bytes() == (out / f"{name}.csv").read_bytes(), name
    # the trial files came along, byte for byte, where the rows point
    t = pd.read_csv(out / "trials.csv")
    for f in t.trial_file.dropna():
        assert (here / "ext" / f).read_bytes() == (lab / "ext" / f).read_bytes()
    with StudyStore.open(here, "ext", create=False) as st:
        assert st.integrity_check() == "ok" and st.imported
        audit = st.audit_log("imported_rows")
        assert len(audit) == 24 + 4 + 2 and {a["actor"] for a in audit} == {"experimenter"}
        # an imported study takes no sessions of its own: records are never mixed
        with pytest.raises(StorageError, match="imported"):
            st.enroll_participant("S03", synthetic=True)
    r = study_cli("status", f"storage.root={here}", "study=ext")
    assert r.returncode == 0 and "imported" in r.stdout and "24 trial row(s)" in r.stdout


def test_parquet_round_trip_keeps_types_and_an_import_without_files_gets_a_report(exported,
                                                                                  tmp_path):
    """Parquet carries column types (CSV cannot: an all-empty column reads back as numbers), so
    a Parquet export imported again exports identical frames."""
    _, out = exported
    here = tmp_path / "here"
    r = _import(here, f"trials={out / 'trials.parquet'}", f"tlx={out / 'tlx.parquet'}",
                f"participants={out / 'participants.parquet'}")
    assert r.returncode == 0, r.stderr
    again = tmp_path / "again"
    assert study_cli("export", f"storage.root={here}", "study=ext", f"out={again}",
                     "formats=[parquet]").returncode == 0
    for name in ("trials", "tlx", "participants"):
        pd.testing.assert_frame_equal(pd.read_parquet(again / f"{name}.parquet"),
                                      pd.read_parquet(out / f"{name}.parquet"))
    reports = tmp_path / "reports"
    r = study_cli("report", f"storage.root={here}", "study=ext", f"out={reports}",
                  cwd=tmp_path, timeout=180)
    assert r.returncode == 0, r.stderr
    md = (reports / "report.md").read_text()
    assert "imported" in md and "sha256" in md and "Workload" in md


def test_trials_alone_are_enough(exported, tmp_path):
    _, out = exported
    here = tmp_path / "here"
    assert _import(here, f"trials={out / 'trials.csv'}").returncode == 0
    with StudyStore.open(here, "ext", create=False) as st:
        assert len(st.trials_table()) == 24 and len(st.tlx_table()) == 0
        assert list(st.participants_table().participant) == ["S01", "S02"]


def _bad(df: pd.DataFrame, what: str) -> pd.DataFrame:
    df = df.copy()
    if what == "condition":
        df.loc[4, "condition"] = "asissted"
    elif what == "duplicate":
        df = pd.concat([df, df.iloc[[6]]], ignore_index=True)
    elif what == "rating":
        df.loc[2, "mental"] = 105
    elif what == "wwl":
        df.loc[1, "wwl"] = df.loc[1, "wwl"] + 3
    elif what == "other_study":
        df.loc[3, "study"] = "elsewhere"
    return df


@pytest.mark.parametrize("table,what,row,words", [
    ("trials", "condition", 5, "condition 'asissted'"),
    ("trials", "duplicate", 25, "duplicate"),
    ("tlx", "rating", 3, "mental 105"),
    ("tlx", "wwl", 2, "wwl"),
    ("trials", "other_study", 4, "study 'elsewhere'"),
])
def test_bad_rows_are_named_and_nothing_is_imported(exported, tmp_path, table, what, row, words):
    _, out = exported
    tables = {n: pd.read_csv(out / f"{n}.csv", keep_default_na=False, na_values=[""])
              for n in ("trials", "tlx")}
    tables[table] = _bad(tables[table], what)
    for n, df in tables.items():
        df.to_csv(tmp_path / f"{n}.csv", index=False)
    here = tmp_path / "here"
    r = _import(here, f"trials={tmp_path / 'trials.csv'}", f"tlx={tmp_path / 'tlx.csv'}")
    assert r.returncode == 2, r.stdout
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert f"{table}.csv" in err and f"{table} row {row}:" in err and words in err, err
    assert "nothing was imported" in err
    assert not (here / "ext" / "study.sqlite").exists()


def test_an_import_never_merges_into_recorded_or_imported_studies(exported, tmp_path):
    lab, out = exported
    r = _import(lab, f"trials={out / 'trials.csv'}")  # the study that has its own records
    assert r.returncode == 2 and "already holds records" in r.stderr
    here = tmp_path / "here"
    assert _import(here, f"trials={out / 'trials.csv'}").returncode == 0
    r = _import(here, f"trials={out / 'trials.csv'}")
    assert r.returncode == 2 and "already holds records" in r.stderr
    with sqlite3.connect(here / "ext" / "study.sqlite") as c:
        assert c.execute("SELECT COUNT(*) FROM imports").fetchone()[0] == 1


def test_a_corrupt_trial_file_stops_the_import(exported, tmp_path):
    import shutil

    lab0, out = exported
    lab = tmp_path / "lab"
    shutil.copytree(lab0, lab)  # corrupt a copy, not the shared study
    t = pd.read_csv(out / "trials.csv")
    victim = lab / "ext" / t.trial_file.dropna().iloc[3]
    victim.write_bytes(victim.read_bytes()[:-10] + b"0123456789")
    here = tmp_path / "here"
    r = _import(here, f"trials={out / 'trials.csv'}", f"trial_files={lab / 'ext'}")
    assert r.returncode == 2 and "trials row 4" in r.stderr and "file_sha256" in r.stderr
    assert not (here / "ext").exists()


def test_unreadable_and_missing_files_are_one_line_errors(tmp_path):
    (tmp_path / "t.xlsx").write_text("x")
    for arg, words in ((f"trials={tmp_path / 'none.csv'}", "no such file"),
                       (f"trials={tmp_path / 't.xlsx'}", "allowed: .csv, .parquet"),
                       ("tlx=x.csv", "trials=")):
        r = _import(tmp_path / "here", arg)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert words in r.stderr, r.stderr


@pytest.mark.parametrize("content, words", [
    (b"study,participant,reason,reason\n", "line 1: column 'reason' appears twice in the header"),
    (b"", "the file is empty (no header line)"),
    (b"study,participant\next,S01\next,S\xe9\n", "line 3: not UTF-8 text (byte 0xe9)"),
    (b"study,participant\next,S01\next,S02,extra\n", "line 3 (row 2): 3 fields, the header has 2"),
])
def test_a_malformed_csv_is_named_by_file_and_line(tmp_path, content, words):
    f = tmp_path / "t.csv"
    f.write_bytes(content)
    r = _import(tmp_path / "here", f"trials={f}")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"trials={f}" in r.stderr and words in r.stderr, r.stderr
    assert not (tmp_path / "here" / "ext").exists()


def test_a_missing_column_names_the_header_line(exported, tmp_path):
    _, out = exported
    t = pd.read_csv(out / "trials.csv").drop(columns=["outcome"])
    t.to_csv(tmp_path / "t.csv", index=False)
    r = _import(tmp_path / "here", f"trials={tmp_path / 't.csv'}")
    assert r.returncode == 2 and "t.csv line 1 (header): trials: missing column(s) outcome" in \
        r.stderr, r.stderr


def test_names_and_undeclared_personal_columns_are_refused(exported, tmp_path):
    _, out = exported
    t = pd.read_csv(out / "trials.csv", keep_default_na=False, na_values=[""])
    named = t.copy()
    named.loc[named.participant == "S01", "participant"] = "Jane Doe"
    named.to_csv(tmp_path / "named.csv", index=False)
    r = _import(tmp_path / "here", f"trials={tmp_path / 'named.csv'}")
    assert r.returncode == 2 and "participant 'Jane Doe' is not a pseudonymous ID" in r.stderr
    p = pd.read_csv(out / "participants.csv", keep_default_na=False, na_values=[""])
    p["email"] = "jane@example.org"
    p.to_csv(tmp_path / "p.csv", index=False)
    r = _import(tmp_path / "here", f"trials={out / 'trials.csv'}", f"participants={tmp_path / 'p.csv'}")
    assert r.returncode == 2, r.stderr
    assert "column 'email' is not a participant field of protocol 'seed'" in r.stderr
    assert not (tmp_path / "here" / "ext").exists()


def test_an_import_killed_after_copying_files_can_be_retried(exported, tmp_path):
    """SIGKILL while the rows are being recorded (the files already copied): nothing is
    recorded, and the retry uses the files in place (same bytes) instead of refusing them."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from harness_helpers import REPO, env

    lab, out = exported
    t = pd.read_csv(out / "trials.csv", keep_default_na=False, na_values=[""])
    n_files = int((t.trial_file.fillna("") != "").sum())
    filler = pd.DataFrame({c: [t[c].iloc[0]] * 40_000 for c in t.columns})
    filler["participant"], filler["trial"] = "X01", range(1, 40_001)
    filler["outcome"], filler["reason"], filler["completion_time_s"] = "aborted", "crash", None
    filler["trial_file"], filler["file_sha256"] = "", ""
    pd.concat([t, filler], ignore_index=True).to_csv(tmp_path / "big.csv", index=False)
    here = tmp_path / "here"
    args = [sys.executable, "-m", "study.cli", "import", f"storage.root={here}", "study=ext",
            f"trials={tmp_path / 'big.csv'}", f"trial_files={lab / 'ext'}"]
    proc = subprocess.Popen(args, cwd=REPO, env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and \
            len(list((here / "ext").rglob("*.trial.zip"))) < n_files:
        time.sleep(0.005)
    assert proc.poll() is None, proc.communicate()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    with sqlite3.connect(here / "ext" / "study.sqlite") as c:
        assert c.execute("SELECT COUNT(*) FROM imports").fetchone()[0] == 0
    r = _import(here, f"trials={tmp_path / 'big.csv'}", f"trial_files={lab / 'ext'}")
    assert r.returncode == 0, r.stderr
    assert f"{n_files} trial file(s) already in place" in r.stdout
    with StudyStore.open(here, "ext", create=False) as store:
        assert len(store.trials_table()) == len(t) + 40_000


def test_an_imported_study_is_read_only_for_study_tlx(exported, tmp_path):
    _, out = exported
    here = tmp_path / "here"
    assert _import(here, f"trials={out / 'trials.csv'}").returncode == 0
    r = study_cli("tlx", f"storage.root={here}", "study=ext", "participant=S01", "block=3",
                  "allow_piped_input=true", input="")
    assert r.returncode == 2 and "study ext was imported (study import): its records are " \
        "read-only" in r.stderr, r.stderr


# -- NASA-TLX data as labs record them --------------------------------------------------------------
#: The seed paper's Table IV: WWL per subject (no assistance, robot-assisted), recorded per block.
SEED_TABLE_IV = {"A": (54.2, 30.5), "B": (77.4, 74.0), "C": (41.2, 24.8), "D": (37.9, 23.8)}
#: Subject labels as the paper has them: a protocol may declare that pattern.
SEED_IDS = "protocol.participant_id_pattern='^[A-D]$'"


def _seed_study(tmp_path):
    """The seed's four subjects as a lab would bring them: a trials table (three test trials per
    condition) and a per-block WWL table holding Table IV's values as printed."""
    trials, tlx = [], []
    for p, (wwl_u, wwl_a) in SEED_TABLE_IV.items():
        for block, condition, wwl in ((1, "unassisted", wwl_u), (2, "assisted", wwl_a)):
            trials += [dict(study="ext", participant=p, session=1, block=block, phase="test",
                            condition=condition, trial=t, attempt=1, peg_from=0, peg_to=1,
                            outcome="success", reason="completed", completion_time_s=50.0 + t,
                            synthetic=False, trial_file="") for t in (1, 2, 3)]
            tlx.append(dict(study="ext", participant=p, block=block, condition=condition,
                            wwl=wwl, entry=1, synthetic=False))
    pd.DataFrame(trials).to_csv(tmp_path / "trials.csv", index=False)
    pd.DataFrame(tlx).to_csv(tmp_path / "wwl.csv", index=False)
    return tmp_path / "trials.csv", tmp_path / "wwl.csv"


def test_a_per_block_wwl_form_imports_the_seeds_table_iv_as_printed(tmp_path):
    from analysis.schema import describe_tlx_form, validate_tlx
    from analysis.units import paired, tlx_values

    trials, wwl = _seed_study(tmp_path)
    here = tmp_path / "here"
    # the manual's form needs the six ratings and weights behind each WWL: refused, one line
    r = _import(here, f"trials={trials}", f"tlx={wwl}", SEED_IDS)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "wwl.csv line 1 (header): tlx: missing column(s) mental" in r.stderr
    assert "nothing was imported" in r.stderr and not (here / "ext").exists()
    r = _import(here, f"trials={trials}", f"tlx={wwl}", SEED_IDS, "protocol.tlx.record=score")
    assert r.returncode == 0, r.stderr
    assert "8 NASA-TLX form(s)" in r.stdout
    with StudyStore.open(here, "ext", create=False) as st:
        tlx = st.tlx_table()
        assert st.tlx_form_spec().id == "weighted-step5-score"
    assert set(tlx.tlx_form) == {"weighted-step5-score"}  # the stored data name the form
    assert list(tlx.wwl) == [v for pair in SEED_TABLE_IV.values() for v in pair]
    form = describe_tlx_form(tlx)
    assert (form.form, form.workload_measure, form.record) == ("weighted-step5-score", "wwl",
                                                               "score")
    wide, left_out = paired(tlx_values(validate_tlx(tlx), "wwl"), measure="wwl")
    assert left_out.empty and list(wide.participant) == ["A", "B", "C", "D"]
    assert wide.unassisted.mean() == pytest.approx(52.675)  # 52.7 to one decimal
    assert wide.assisted.mean() == pytest.approx(38.275)  # 38.3
    assert (round(wide.unassisted.mean(), 1), round(wide.assisted.mean(), 1)) == (52.7, 38.3)


@pytest.mark.parametrize("change, drop, protocol, words", [
    ({"mental": 52}, [], [], "tlx row 1: mental 52 is not a multiple of 5; ratings are 0-100 in "
                             "steps of 5"),
    ({"mental": 52.5}, ["tlx_form"], ["protocol.tlx.resolution=step1"],
     "tlx row 1: mental 52.5 is not a whole number; ratings are whole numbers 0-100"),
    ({"tlx_form": "raw-step5-scales"}, [], [],
     "tlx row 1: tlx_form 'raw-step5-scales' is not the protocol's NASA-TLX form "
     "'weighted-step5-scales'"),
    ({}, ["tlx_form", "wwl"], ["protocol.tlx.weighting=raw"],
     "tlx row 1: w_mental 5 has no place in this form: the form raw-step5-scales has no "
     "pairwise comparisons"),
])
def test_tlx_rows_are_validated_against_the_declared_form(exported, tmp_path, change, drop,
                                                          protocol, words):
    from study.errors import UserError

    _, out = exported
    tlx = pd.read_csv(out / "tlx.csv", keep_default_na=False, na_values=[""]).drop(columns=drop)
    for col, value in change.items():
        tlx[col] = tlx[col].astype(object)
        tlx.loc[0, col] = value
    if "w_mental" in words:
        tlx.loc[0, "w_mental"] = 5  # a raw TLX row still carrying its weights
    tlx.to_csv(tmp_path / "tlx.csv", index=False)
    here = tmp_path / "here"
    with pytest.raises(UserError) as info:
        _import_in_process(here, f"trials={out / 'trials.csv'}", f"tlx={tmp_path / 'tlx.csv'}",
                           *protocol)
    assert words in str(info.value) and "nothing was imported" in str(info.value)
    assert not (here / "ext" / "study.sqlite").exists()


def test_a_step1_form_takes_whole_number_ratings_and_records_its_form(exported, tmp_path):
    _, out = exported
    tlx = pd.read_csv(out / "tlx.csv", keep_default_na=False, na_values=[""])
    tlx = tlx.drop(columns=["tlx_form"])
    tlx.loc[0, "mental"] += 2  # 2 off the 5-point grid
    tlx.loc[0, "wwl"] += 2 * tlx.loc[0, "w_mental"] / 15
    tlx.loc[0, "raw_tlx"] += 2 / 6
    tlx.to_csv(tmp_path / "tlx.csv", index=False)
    here = tmp_path / "here"
    _import_in_process(here, f"trials={out / 'trials.csv'}", f"tlx={tmp_path / 'tlx.csv'}",
                       "protocol.tlx.resolution=step1")
    with StudyStore.open(here, "ext", create=False) as st:
        assert set(st.tlx_table().tlx_form) == {"weighted-step1-scales"}


def _import_in_process(root, *args):
    """`study import` as the dispatcher runs it, in this process (composed, validated, run)."""
    from study.config import compose, to_object
    from study.verbs.import_records import run

    return run(to_object(compose("import", [f"storage.root={root}", "study=ext", *args]),
                         "import"))
