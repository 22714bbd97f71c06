"""``study import``: tidy tables of a study run elsewhere, validated all-or-nothing, recorded so
that report, status and export work on them, and export -> import round-trips a study unchanged."""
from __future__ import annotations

import sqlite3
import sys
from contextlib import closing
from pathlib import Path

import pandas as pd
import pytest

from harness_helpers import enroll_and_start, run_session, study_cli
from study.storage import StudyStore
from study.storage.store import StorageError
from study.session.model_forms import model_form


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
                  cwd=tmp_path)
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
    with closing(sqlite3.connect(here / "ext" / "study.sqlite")) as c:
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
    r = _import(tmp_path / "here", f"trials={out / 'trials.csv'}",
                f"participants={tmp_path / 'p.csv'}")
    assert r.returncode == 2, r.stderr
    assert "column 'email' is not a participant field of protocol 'seed'" in r.stderr
    assert not (tmp_path / "here" / "ext").exists()


def test_an_imported_study_is_read_only_for_study_tlx(exported, tmp_path):
    _, out = exported
    here = tmp_path / "here"
    assert _import(here, f"trials={out / 'trials.csv'}").returncode == 0
    r = study_cli("tlx", f"storage.root={here}", "study=ext", "participant=S01", "block=3",
                  "allow_piped_input=true", input="")
    assert r.returncode == 2 and "study ext was imported (study import): its records are " \
        "read-only" in r.stderr, r.stderr


# -- NASA-TLX data as labs record them ------------------------------------------------------------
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


# -- the codebook is the validator ----------------------------------------------------------------
def _table(out, name="trials"):
    return pd.read_csv(out / f"{name}.csv", keep_default_na=False, na_values=[""])


def _one_line_refusal(r, file, *words):
    """A refusal as the user sees it: exit status 2, one line naming the file and ``words``,
    nothing imported."""
    err = r.stderr.strip()
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert len(err.splitlines()) == 1, err
    assert str(file) in err, err
    for w in words:
        assert w in err, (w, err)
    return err


def _set(df, row, column, value):
    df[column] = df[column].astype(object)
    df.loc[row - 1, column] = value
    return df


@pytest.mark.parametrize("column, value, words", [
    ("started_at", "yesterday", ("started_at 'yesterday' is not an ISO 8601 date and time",
                                 "allowed: e.g. 2026-12-22T06:13:38.863Z")),
    ("ended_at", "2020-01-01T00:00:00.000Z", ("ended_at '2020-01-01T00:00:00.000Z' is before "
                                              "started_at", "allowed: ended_at not before "
                                              "started_at")),
    ("assist_fraction", 1.5, ("assist_fraction 1.5 is above 1", "allowed: 0 to 1")),
    ("rcm_error_max_mm", -3, ("rcm_error_max_mm -3", "is below 0", "allowed: 0 or more")),
    ("seed", "seedy", ("seed 'seedy' is not a number", "allowed: whole number 0 ..")),
    ("participant_index", -4, ("participant_index -4", "is below 0", "allowed: 0 to")),
    ("participant_index", 7, ("participant_index 7", "differs from 0 in row 1 of participant "
                              "'S01'")),
    ("completion_time_s", 12.5, None),  # on a failed trial: see below
    ("file_sha256", "ABC", ("file_sha256 'ABC' is not allowed", "64 lowercase hex digits")),
    ("orientation_corrections", 0.5, ("orientation_corrections 0.5 is not a whole number",)),
    ("seq", "", ("seq is empty", "a whole number is required")),
])
def test_every_codebook_column_is_checked_with_one_line_naming_row_column_value_and_allowed(
        exported, tmp_path, column, value, words):
    """The columns beyond the required ones are checked as the codebook defines them (each of
    these was accepted before), with the codebook's cross-column rules."""
    _, out = exported
    t = _set(_table(out), 3, column, value)
    if column == "completion_time_s":  # a completion time for a failure: the codebook's rule
        t = _set(_set(t, 3, "outcome", "failed"), 3, "reason", "timeout")
        words = ("completion_time_s 12.5 is given for outcome 'failed'",
                 "allowed: empty unless the outcome is success")
    t.to_csv(tmp_path / "t.csv", index=False)
    r = _import(tmp_path / "here", f"trials={tmp_path / 't.csv'}")
    _one_line_refusal(r, tmp_path / "t.csv", "trials row 3: ", *words, "nothing was imported")
    assert not (tmp_path / "here" / "ext").exists()


@pytest.mark.parametrize("name, words", [
    ("no\x00te", "column name 'no\\x00te' holds the control character U+0000"),
    ("=HYPERLINK(\"x\")", "starts with '=', which a spreadsheet runs as a formula"),
    ("@sum", "starts with '@'"),
    ("-x", "starts with '-'"),
    ("", "column name '' is empty"),
])
def test_column_names_with_control_characters_or_formulas_are_refused(exported, tmp_path, name,
                                                                        words):
    """Extra columns are kept, but their names are checked, in CSV and Parquet alike."""
    _, out = exported
    t = _table(out)
    t[name] = "x"
    t.to_csv(tmp_path / "t.csv", index=False)
    r = _import(tmp_path / "here", f"trials={tmp_path / 't.csv'}")
    _one_line_refusal(r, tmp_path / "t.csv", "line 1 (header)", words, "nothing was imported")
    if name:  # Parquet cannot hold an empty name through pandas
        t.to_parquet(tmp_path / "t.parquet", index=False)
        r = _import(tmp_path / "here", f"trials={tmp_path / 't.parquet'}")
        _one_line_refusal(r, tmp_path / "t.parquet", "(header)", words)
    assert not (tmp_path / "here" / "ext").exists()


def test_an_extra_column_with_a_plain_name_is_kept(exported, tmp_path):
    _, out = exported
    t = _table(out)
    t["lab_note"] = "ok"
    t.to_csv(tmp_path / "t.csv", index=False)
    here = tmp_path / "here"
    assert _import(here, f"trials={tmp_path / 't.csv'}").returncode == 0
    with StudyStore.open(here, "ext", create=False) as st:
        assert list(st.trials_table().lab_note) == ["ok"] * len(t)


def test_a_huge_cell_and_a_huge_file_are_one_line_refusals(exported, tmp_path):
    """A 10 MB cell was a _csv.Error traceback; a file over the limit is refused before it is
    read (a sparse file: no disk is used)."""
    from analysis.codebook import MAX_CELL_CHARS, MAX_TABLE_BYTES

    _, out = exported
    t = _set(_table(out), 2, "reason", "x" * 10_000_000)
    t.to_csv(tmp_path / "t.csv", index=False)
    r = _import(tmp_path / "here", f"trials={tmp_path / 't.csv'}")
    _one_line_refusal(r, tmp_path / "t.csv", "line 3 (row 2): column 'reason'",
                      "is 10000000 characters long", f"allowed: at most {MAX_CELL_CHARS}")
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:
        fh.truncate(MAX_TABLE_BYTES + 1)
    r = _import(tmp_path / "here", f"trials={big}")
    _one_line_refusal(r, big, f"the file is {MAX_TABLE_BYTES + 1} bytes",
                      f"allowed: a table of at most {MAX_TABLE_BYTES} bytes")
    t.to_parquet(tmp_path / "t.parquet", index=False)
    r = _import(tmp_path / "here", f"trials={tmp_path / 't.parquet'}")
    _one_line_refusal(r, tmp_path / "t.parquet", "trials row 2: column 'reason'",
                      "is 10000000 characters long")
    assert not (tmp_path / "here" / "ext").exists()


def test_a_text_typed_number_is_stored_and_exported_as_a_number(exported, tmp_path):
    """A Parquet table whose completion times (and sessions) are text: accepted, stored and
    exported as numbers, as the codebook types them."""
    _, out = exported
    t = pd.read_parquet(out / "trials.parquet")
    t["completion_time_s"] = t.completion_time_s.map(lambda v: None if pd.isna(v) else repr(v))
    t["session"] = t.session.astype(str)
    t["synthetic"] = t.synthetic.map({True: "yes", False: "no"})
    assert t.completion_time_s.map(type).eq(str).all()
    t.to_parquet(tmp_path / "t.parquet", index=False)
    here = tmp_path / "here"
    r = _import(here, f"trials={tmp_path / 't.parquet'}")
    assert r.returncode == 0, r.stderr
    again = tmp_path / "again"
    assert study_cli("export", f"storage.root={here}", "study=ext", f"out={again}").returncode == 0
    back = pd.read_parquet(again / "trials.parquet")
    assert back.completion_time_s.dtype == "float64" and back.session.dtype == "int64"
    assert back.synthetic.dtype == bool
    pd.testing.assert_frame_equal(back, pd.read_parquet(out / "trials.parquet"))
    assert (again / "trials.csv").read_bytes() == (out / "trials.csv").read_bytes()


def test_a_participants_table_with_the_protocols_fields_is_checked_not_a_traceback(exported,
                                                                                 tmp_path):
    """A participant field of the protocol (handedness) was a NameError; now its values are
    checked against the protocol's allowed ones, and the codebook's rules hold."""
    _, out = exported
    p = _table(out, "participants")
    p["handedness"] = ["left", "sideways"]
    p.to_csv(tmp_path / "p.csv", index=False)
    here = tmp_path / "here"
    r = _import(here, f"trials={out / 'trials.csv'}", f"participants={tmp_path / 'p.csv'}")
    _one_line_refusal(r, tmp_path / "p.csv", "participants row 2: handedness 'sideways' is not "
                      "one of right, left, ambidextrous, prefer_not_to_say",
                      "nothing was imported")
    for column, value, words in (
            ("participant_index", -4, "participant_index -4 is below 0"),
            ("participant_index", 0, "participant_index 0 appears twice (row 1)"),
            ("consent_method", "prompt", "consent_method 'prompt' for a synthetic participant"),
            ("enrolled_at", "2026-12-22 06:13", "enrolled_at '2026-12-22 06:13' is not an ISO "
                                                "8601 date")):
        bad = _set(_table(out, "participants"), 2, column, value)
        bad.to_csv(tmp_path / "p.csv", index=False)
        r = _import(here, f"trials={out / 'trials.csv'}", f"participants={tmp_path / 'p.csv'}")
        _one_line_refusal(r, tmp_path / "p.csv", "participants row 2: ", words)
    assert not (here / "ext").exists()
    p["handedness"] = ["left", None]
    p.to_csv(tmp_path / "p.csv", index=False)
    r = _import(here, f"trials={out / 'trials.csv'}", f"participants={tmp_path / 'p.csv'}")
    assert r.returncode == 0, r.stderr
    with StudyStore.open(here, "ext", create=False) as st:
        assert list(st.participants_table().handedness.fillna("")) == ["left", ""]


def test_a_tlx_table_is_checked_beyond_its_form(exported, tmp_path):
    _, out = exported
    for column, value, words in (("entered_at", "today", "entered_at 'today' is not an ISO 8601"),
                                 ("model_output", False, "model_output False with source "
                                                         "'model'"),
                                 ("session", 0, "session 0 is below 1")):
        f = _set(_table(out, "tlx"), 2, column, value)
        f.to_csv(tmp_path / "f.csv", index=False)
        r = _import(tmp_path / "here", f"trials={out / 'trials.csv'}", f"tlx={tmp_path / 'f.csv'}")
        _one_line_refusal(r, tmp_path / "f.csv", "tlx row 2: ", words, "nothing was imported")


def test_timestamps_with_a_utc_offset_are_iso_8601_too(exported, tmp_path):
    _, out = exported
    t = _set(_table(out), 1, "started_at", "2026-12-22T07:13:38+01:00")
    t.to_csv(tmp_path / "t.csv", index=False)
    assert _import(tmp_path / "here", f"trials={tmp_path / 't.csv'}").returncode == 0


# -- trial_file names only the harness's trial files ----------------------------------------------
@pytest.mark.parametrize("value", [
    "segmenter.pt", "locks/S01.lock", "/etc/passwd", "trials/S01/../../segmenter.pt",
    "trials\\S01\\s01-b01-t01-a1.trial.zip", "trials/S02/s01-b01-t01-a1.trial.zip",
    "trials/S01/notes.trial.zip", "trials/S01/sub/s01-b01-t01-a1.trial.zip",
    "evaluation/s01-b01-t01-a1.trial.zip", "trials/S01/s01-b01-t01-a1.trial.zip.bak",
])
def test_a_trial_file_outside_the_harness_pattern_is_refused(exported, tmp_path, value):
    """With or without trial_files=, a row names a trial file of its own participant in the
    harness's pattern, or nothing (these were accepted, or refused without saying what is
    allowed)."""
    from study.errors import UserError

    lab, out = exported
    t = _set(_table(out), 3, "trial_file", value)
    t.to_csv(tmp_path / "t.csv", index=False)
    here = tmp_path / "here"
    for files in ([f"trial_files={lab / 'ext'}"], []):
        with pytest.raises(UserError) as info:
            _import_in_process(here, f"trials={tmp_path / 't.csv'}", *files)
        msg = str(info.value)
        assert "\n" not in msg and str(tmp_path / "t.csv") in msg, msg
        assert f"trials row 3: trial_file {value!r}" in msg, msg
        assert "allowed: trials/S01/sNN-bNN-tNN-aN.trial.zip (the row's participant)" in msg
        assert "nothing was imported" in msg
        assert not (here / "ext").exists()


def test_a_foreign_file_cannot_be_planted_and_symlinks_are_refused(exported, tmp_path):
    import shutil

    lab0, out = exported
    lab = tmp_path / "lab"
    shutil.copytree(lab0, lab, symlinks=True)
    (lab / "ext" / "segmenter.pt").write_bytes(b"not a model")
    t = _table(out)
    here = tmp_path / "here"
    bad = _set(t.copy(), 2, "trial_file", "segmenter.pt")
    bad.to_csv(tmp_path / "t.csv", index=False)
    r = _import(here, f"trials={tmp_path / 't.csv'}", f"trial_files={lab / 'ext'}")
    _one_line_refusal(r, tmp_path / "t.csv", "trial_file 'segmenter.pt'")
    assert not (here / "ext" / "segmenter.pt").exists()
    # the source is a symbolic link (to an identical file): refused
    rel = t.trial_file.iloc[1]
    src = lab / "ext" / rel
    shutil.copyfile(src, tmp_path / "copy.zip")
    src.unlink()
    src.symlink_to(tmp_path / "copy.zip")
    r = _import(here, f"trials={out / 'trials.csv'}", f"trial_files={lab / 'ext'}")
    _one_line_refusal(r, out / "trials.csv", "trials row 2:", "is a symbolic link",
                      "allowed: a regular file inside trial_files=")
    src.unlink()
    shutil.copyfile(tmp_path / "copy.zip", src)
    # a participant's folder that is a link to outside the source folder: refused
    outside = tmp_path / "outside"
    shutil.move(str(lab / "ext" / "trials" / "S02"), outside)
    (lab / "ext" / "trials" / "S02").symlink_to(outside)
    r = _import(here, f"trials={out / 'trials.csv'}", f"trial_files={lab / 'ext'}")
    _one_line_refusal(r, out / "trials.csv", "trials row 13:", f"resolves to {outside}",
                      "outside trial_files=")
    assert not (here / "ext").exists()


# -- all or nothing, files included ---------------------------------------------------------------
def _study_bin():
    from harness_helpers import REPO

    exe = REPO / ".venv" / "bin" / "study"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "study.cli"]


def _run_study(tmp_path, *args, kill_at=None):
    """``study VERB ...`` as the user runs it (.venv/bin/study, in tmp_path), optionally killed
    (SIGKILL) at a kill point of study.faults."""
    import subprocess

    from harness_helpers import env

    e = env()
    e["MUJOCO_GL"] = "egl"
    e.pop("STUDY_KILL_AT", None)
    if kill_at:
        e["STUDY_KILL_AT"] = kill_at
    return subprocess.run(_study_bin() + list(args), cwd=tmp_path, env=e, capture_output=True,
                          text=True, timeout=120)


def _import_args(root, out, lab):
    return ["import", f"storage.root={root}", "study=ext", f"trials={out / 'trials.csv'}",
            f"tlx={out / 'tlx.csv'}", f"participants={out / 'participants.csv'}",
            f"trial_files={lab / 'ext'}"]


@pytest.fixture(scope="module")
def clean_import(exported, tmp_path_factory):
    """A clean import of the exported study with its trial files: what every retried or
    finished import must equal."""
    lab, out = exported
    root = tmp_path_factory.mktemp("clean") / "studies"
    r = _run_study(root.parent, *_import_args(root, out, lab))
    assert r.returncode == 0, r.stderr
    return root


def _records(root):
    with StudyStore.open(root, "ext", create=False) as st:
        tables = (st.trials_table(), st.tlx_table(), st.participants_table())
        rows = [tuple(r) for r in st.conn.execute(
            "SELECT table_name, row_number, row_json FROM imported_rows ORDER BY id")]
    files = {p.relative_to(root / "ext").as_posix(): p.read_bytes()
             for p in (root / "ext" / "trials").rglob("*") if p.is_file()}
    return tables, rows, files


def _assert_same_records(root, clean):
    (t, f, p), rows, files = _records(root)
    (t0, f0, p0), rows0, files0 = _records(clean)
    pd.testing.assert_frame_equal(t, t0)
    pd.testing.assert_frame_equal(f, f0)
    pd.testing.assert_frame_equal(p, p0)
    assert rows == rows0 and files.keys() == files0.keys() and files == files0


def _nothing_left_over(root):
    from study.storage.imports import STAGING_DIR

    assert not (root / "ext" / STAGING_DIR).exists()
    assert [p for p in root.rglob("*") if p.name.endswith(".tmp")] == []


def test_verify_knows_the_imported_files_and_checks_them_against_their_rows(exported,
                                                                            clean_import,
                                                                            tmp_path):
    """Every imported file was an orphan to study verify; now each is checked against its
    imported row's SHA-256."""
    import shutil

    r = _run_study(tmp_path, "verify", f"storage.root={clean_import}", "study=ext")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "24 recorded file(s)" in r.stdout and "0 found" in r.stdout
    root = tmp_path / "studies"
    shutil.copytree(clean_import, root)
    victim = sorted((root / "ext" / "trials" / "S01").iterdir())[3]
    victim.write_bytes(victim.read_bytes()[:-10] + b"0123456789")
    r = _run_study(tmp_path, "verify", f"storage.root={root}", "study=ext")
    assert r.returncode == 1, r.stdout + r.stderr
    line = [x for x in r.stdout.splitlines() if "trial_file:" in x]
    assert len(line) == 1 and "imported trials row 4" in line[0] and victim.name in line[0]
    assert "SHA-256 differs" in line[0]


@pytest.mark.parametrize("point, then", [
    ("import_files_copied", "import"),
    ("import_committed", "verify"),
    ("import_committed", "import"),
])
def test_a_killed_import_is_all_or_nothing_files_included(exported, clean_import, tmp_path,
                                                         point, then):
    """SIGKILL at each kill point of the import, then the import run again or study verify:
    the records equal a clean import's, verify finds nothing wrong, nothing is left over.
    Killed before the commit nothing counts (the files only ever were in staging); killed after
    it the commit is the point of truth and the next open publishes the staged files."""
    from study.storage.imports import STAGING_DIR

    lab, out = exported
    root = tmp_path / "studies"
    r = _run_study(tmp_path, *_import_args(root, out, lab), kill_at=point)
    assert r.returncode == -9, (r.stdout, r.stderr)
    staged = list((root / "ext" / STAGING_DIR).rglob("*.trial.zip"))
    assert len(staged) == 24  # copied and synced, never at their final names before publishing
    assert not (root / "ext" / "trials").exists()
    with closing(sqlite3.connect(root / "ext" / "study.sqlite")) if point == "import_committed" \
            else _no_db(root) as c:
        if c is not None:
            assert c.execute("SELECT COUNT(*) FROM imports").fetchone()[0] == 1
    if then == "import":
        r = _run_study(tmp_path, *_import_args(root, out, lab))
        if point == "import_committed":  # committed: a second import is refused, files published
            assert r.returncode == 2 and "already holds records" in r.stderr, r.stderr
        else:
            assert r.returncode == 0, r.stderr
            assert "24 trial file(s)" in r.stdout
    r = _run_study(tmp_path, "verify", f"storage.root={root}", "study=ext")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "24 recorded file(s)" in r.stdout
    _assert_same_records(root, clean_import)
    _nothing_left_over(root)


class _no_db:
    """No database yet (killed before the rows were stored): nothing to look into."""

    def __init__(self, root):
        assert not (root / "ext" / "study.sqlite").exists()

    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def test_an_open_of_the_study_finishes_publishing_a_committed_import(exported, clean_import,
                                                                     tmp_path):
    lab, out = exported
    root = tmp_path / "studies"
    r = _run_study(tmp_path, *_import_args(root, out, lab), kill_at="import_committed")
    assert r.returncode == -9
    with StudyStore.open(root, "ext", create=False) as st:
        assert st.imported and len(st.trials_table()) == 24
    _assert_same_records(root, clean_import)
    _nothing_left_over(root)


def test_what_an_earlier_killed_import_left_is_treated_as_an_empty_study(exported, clean_import,
                                                                         tmp_path):
    """An earlier version's killed import: a database without records, some trial files copied
    into place and a half-written temporary copy. The import is simply run again: the files in
    place are used (same bytes), the temporary copy goes."""
    import shutil

    lab, out = exported
    root = tmp_path / "studies"
    StudyStore.open(root, "ext").close()
    t = _table(out)
    for rel in t.trial_file.iloc[:5]:
        (root / "ext" / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(lab / "ext" / rel, root / "ext" / rel)
    tmp = root / "ext" / "trials" / "S01" / f".{Path(t.trial_file.iloc[5]).name}.4242.tmp"
    tmp.write_bytes((lab / "ext" / t.trial_file.iloc[5]).read_bytes()[:311_000])
    r = _run_study(tmp_path, *_import_args(root, out, lab))
    assert r.returncode == 0, r.stderr
    assert "5 trial file(s) already in place" in r.stdout
    r = _run_study(tmp_path, "verify", f"storage.root={root}", "study=ext")
    assert r.returncode == 0, r.stdout + r.stderr
    _assert_same_records(root, clean_import)
    _nothing_left_over(root)


def test_a_refused_file_after_staging_leaves_nothing(exported, tmp_path):
    """A file in place with other content is refused under the import lock: the study folder is
    as it was, with no staging folder."""
    lab, out = exported
    root = tmp_path / "studies"
    StudyStore.open(root, "ext").close()
    rel = _table(out).trial_file.iloc[0]
    (root / "ext" / rel).parent.mkdir(parents=True)
    (root / "ext" / rel).write_bytes(b"other")
    r = _run_study(tmp_path, *_import_args(root, out, lab))
    _one_line_refusal(r, out / "trials.csv", "already exists with other content")
    _nothing_left_over(root)
    with closing(sqlite3.connect(root / "ext" / "study.sqlite")) as c:
        assert c.execute("SELECT COUNT(*) FROM imports").fetchone()[0] == 0


def test_one_import_at_a_time(exported, tmp_path):
    from study.errors import UserError
    from study.storage.imports import import_lock

    _, out = exported
    here = tmp_path / "here"
    (here / "ext").mkdir(parents=True)
    with import_lock(here / "ext", "ext"):
        with pytest.raises(UserError, match="another study import into study ext is running"):
            _import_in_process(here, f"trials={out / 'trials.csv'}")
    _import_in_process(here, f"trials={out / 'trials.csv'}")
