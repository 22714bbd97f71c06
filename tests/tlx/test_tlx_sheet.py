"""The printable NASA-TLX paper form (study tlx sheet=FILE.pdf): a PDF, owner-only, with the
participant, block, six scales, their anchors and the 15 pairs in the order and sides the file
entry (study tlx ... file=) reads; an existing file is refused unless overwrite=true."""
import re
import shutil
import stat
import subprocess

import pytest

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec
from study.tlx.paper import read_paper_form, template
from study.tlx.scales import BY_KEY, SUBSCALES, TlxError
from study.tlx.sheet import sheet_pairs, write_sheet


def _text(pdf) -> str:
    if shutil.which("pdftotext") is None:
        pytest.skip("pdftotext (poppler-utils) is not installed")
    return subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True,
                          text=True, check=True).stdout


def test_the_sheet_is_the_form_the_file_entry_reads(tmp_path):
    pdf = write_sheet(tmp_path / "P07-b2.pdf", participant="P07", block=2, study="pilot")
    assert pdf.read_bytes()[:5] == b"%PDF-"
    assert stat.S_IMODE(pdf.stat().st_mode) == 0o600
    text = _text(pdf)
    assert "participant: P07" in text and "block: 2" in text and "study: pilot" in text
    assert DEFAULT_FORM.id in text and "Entered by (initials)" in text
    for s in SUBSCALES:
        assert s.name in text and s.question in text
    assert text.count("Low") == 5 and text.count("High") == 5
    assert "Good" in text and "Poor" in text
    printed = [(int(m[1]), m[2].strip(), m[3].strip()) for m in
               re.finditer(r"^\s*(\d+)\.\s+(.+?)\s{2,}or\s{2,}(.+?)\s*$", text, re.M)]
    names = {s.name: s.key for s in SUBSCALES}
    assert [(n, names[a], names[b]) for n, a, b in printed] == \
        [(i, a, b) for i, (a, b) in enumerate(sheet_pairs(), start=1)]
    # the file entry reads the picks in that order and with those sides
    text_file = template().replace("participant:", "participant: P07").replace(
        "block:", "block: 2")
    for k in BY_KEY:
        text_file = text_file.replace(f"  {k}:\n", f"  {k}: 40\n")
    text_file = re.sub(r"- \[(\w+), (\w+), \]", r"- [\1, \2, \2]", text_file)
    (tmp_path / "s.yaml").write_text(text_file)
    form = read_paper_form(tmp_path / "s.yaml", participant="P07", block=2)
    assert [(p.order, p.left, p.right) for p in form.picks] == \
        [(n, names[a], names[b]) for n, a, b in printed]


def test_an_existing_sheet_is_refused_unless_overwrite(tmp_path):
    pdf = tmp_path / "s.pdf"
    pdf.write_bytes(b"keep")
    with pytest.raises(TlxError, match="exists; give overwrite=true"):
        write_sheet(pdf, participant="P01", block=1)
    assert pdf.read_bytes() == b"keep"
    write_sheet(pdf, participant="P01", block=1, overwrite=True)
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_raw_and_score_only_sheets_say_their_kind(tmp_path):
    raw = _text(write_sheet(tmp_path / "r.pdf", participant="P01", block=1,
                            spec=TlxFormSpec.from_id("raw-step5-scales")))
    assert "raw TLX" in raw and "no pairwise comparisons" in raw and "Pairwise" not in raw
    score = _text(write_sheet(tmp_path / "w.pdf", participant="P01", block=1,
                              spec=TlxFormSpec.from_id("weighted-step5-score")))
    assert "score only" in score and "Mental Demand" in score
    assert sheet_pairs(TlxFormSpec.from_id("raw-step5-scales")) == []
