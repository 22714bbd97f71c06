"""The codebook written beside every export describes exactly the columns the export holds, from
the same constants the import validates against; docs/data-dictionary.md is generated from it."""
from pathlib import Path

import pandas as pd

from analysis.codebook import CODEBOOK, codebook, data_dictionary
from analysis.schema import TLX_COLUMNS, TRIAL_COLUMNS, TRIAL_OPTIONAL_COLUMNS
from harness_helpers import enroll_and_start, run_session
from study.storage import StudyStore
from study.session.model_forms import model_form
from study.verbs.export import export_tables

REPO = Path(__file__).resolve().parents[2]


def test_every_column_the_import_checks_is_described():
    names = {t: {c.name for c in cols} for t, cols in CODEBOOK.items()}
    assert set(TRIAL_COLUMNS) | set(TRIAL_OPTIONAL_COLUMNS) <= names["trials"]
    assert set(TLX_COLUMNS) <= names["tlx"]
    book = codebook()
    assert book.required_by_import.sum() == len(TRIAL_COLUMNS) + len(TLX_COLUMNS)
    assert (book.meaning.str.len() > 10).all()


def test_the_export_writes_a_codebook_of_its_own_columns(tmp_path):
    store = StudyStore.open(tmp_path / "studies", "cb")
    try:
        for code, synthetic in (("P01", True), ("P02", False)):
            _, session = enroll_and_start(store, code, synthetic=synthetic)
            run_session(store, session.id)
            for b in session.plan["blocks"]:
                if b["tlx"] and synthetic:
                    model_form(store, session.id, b["block"])
        out = tmp_path / "export"
        export_tables(store, out)
    finally:
        store.close()
    book = pd.read_csv(out / "codebook.csv", keep_default_na=False)
    for table in ("trials", "tlx", "participants"):
        exported = list(pd.read_csv(out / f"{table}.csv", nrows=0).columns)
        assert list(book[book.table == table].column) == exported, table
    fields = book[(book.table == "participants") & (book.column == "handedness")]
    assert fields.allowed.iloc[0] == "right, left, ambidextrous, prefer_not_to_say"
    assert "model_output" in set(book.column) and "| `seq` |" in (out / "codebook.md").read_text()


def test_the_data_dictionary_is_generated_from_the_codebook():
    """Regenerate with: python -m analysis.codebook > docs/data-dictionary.md"""
    assert (REPO / "docs" / "data-dictionary.md").read_text() == data_dictionary()
