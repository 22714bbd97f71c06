"""``report.pdf``, written by the report itself (``write_report(pdf=True)``, ``study report``):
print-ready, with no browser header or footer (no date, no ``file://`` address), a page number
on every page, no table row split across pages, and every font embedded. Needs Chromium and
poppler-utils (pdftotext, pdfinfo, pdffonts), skipped without them as the print tests are."""
from __future__ import annotations

import json
import re
import subprocess

import pandas as pd
import pytest

from analysis.report import write_report
from report_testdata import (VALIDITY_PROTOCOL, VALIDITY_PROVENANCE, segmentation_inputs,
                             validity_study)
from report_tools import pdf_text, require_tools

#: A browser's print header: a date and time ("12/22/26, 7:25 AM") or an ISO date.
_DATE = re.compile(r"\b\d{1,2}/\d{1,2}/\d{2,4},?\s+\d{1,2}:\d{2}|\b20\d\d-\d\d-\d\d\b")


def _pages(pdf) -> int:
    r = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, timeout=60)
    return int(re.search(r"^Pages:\s+(\d+)", r.stdout, re.M).group(1))


def _page_text(pdf, page: int) -> str:
    r = subprocess.run(["pdftotext", "-layout", "-enc", "UTF-8", "-f", str(page), "-l", str(page),
                        str(pdf), "-"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    require_tools("chromium", "pdftotext", "pdfinfo", "pdffonts")
    out = tmp_path_factory.mktemp("pdf") / "report"
    t, f = validity_study(4)
    write_report(out, t, f, VALIDITY_PROVENANCE, segmentation_inputs(), protocol=VALIDITY_PROTOCOL,
                 pdf=True)
    return out


def test_the_report_writes_its_pdf_without_a_browser_header_and_with_page_numbers(report):
    pdf = report / "report.pdf"
    assert pdf.stat().st_size > 10_000
    assert "report.pdf" in json.loads((report / "manifest.json").read_text())["files"]
    text = pdf_text(pdf)
    assert "Results: paired t-tests" in text
    assert "file://" not in text and "report.html" not in text
    assert not _DATE.search(text), _DATE.search(text).group(0)
    n = _pages(pdf)
    assert n >= 3
    for page in range(1, n + 1):          # the number at the foot of every page
        lines = [ln.strip() for ln in _page_text(pdf, page).splitlines() if ln.strip()]
        assert lines[-1] == f"{page} / {n}", (page, lines[-3:])


def test_every_font_of_the_pdf_is_embedded(report):
    r = subprocess.run(["pdffonts", str(report / "report.pdf")], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    rows = r.stdout.splitlines()[2:]
    assert rows
    for row in rows:          # name, type, encoding, emb, sub, uni, object, ID
        fields = row.split()
        assert fields[-5] == "yes", row


def test_no_table_row_is_split_across_pages(tmp_path):
    """A table of 150 rows whose text cells wrap over several lines: each row's first and last
    words are on the same page."""
    require_tools("chromium", "pdftotext", "pdfinfo")
    from analysis.print_pdf import write_pdf
    from analysis.render import Table, to_html_doc

    words = " ".join(["wrapping"] * 40)
    df = pd.DataFrame({"row": range(150),
                       "note": [f"first{i:03d} {words} last{i:03d}" for i in range(150)],
                       "value": [i / 7 for i in range(150)]})
    html = tmp_path / "long.html"
    html.write_text(to_html_doc([Table(df, "A long table")], "long"))
    pdf = write_pdf(html, tmp_path / "long.pdf")
    n = _pages(pdf)
    assert n >= 3
    where = {}
    for page in range(1, n + 1):
        text = _page_text(pdf, page)
        for m in re.finditer(r"(first|last)(\d{3})", text):
            where.setdefault(m.group(2), {})[m.group(1)] = page
    assert len(where) == 150
    split = [k for k, v in where.items() if v.get("first") != v.get("last")]
    assert not split, split
