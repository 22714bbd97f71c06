"""The report as a reader gets it: at 1280 px every table of the HTML fits the window; printed to
PDF by headless Chromium every column of every table is on the page (the results table's
headers and numbers included); the LaTeX tables compile with pdflatex in a minimal document
(booktabs, graphicx), each within the text width. Needs Chromium, pdftotext and pdflatex with
booktabs (report_tools); one validity-study report serves every test."""
from __future__ import annotations

import html
import json
import re
import subprocess

import pandas as pd
import pytest

from analysis.results_table import results_table
from analysis.tables import LATEX_PACKAGES
from report_testdata import validity_report
from report_tools import (chromium, pdf_text, print_to_pdf, require_latex_package, require_tools,
                          squeeze)

#: Appended to a copy of the page: records, after layout, the tables that do not fit the text
#: column or the window (their captions), and the window's width.
_MEASURE = """<script>(function(){
const vw = document.documentElement.clientWidth, text = document.body.getBoundingClientRect().right;
const over = [...document.querySelectorAll('table')].filter(t => {
  const r = t.getBoundingClientRect().right; return r > vw + 0.5 || r > text + 0.5; })
  .map(t => (t.querySelector('caption') || {}).textContent || '(no caption)');
document.body.setAttribute('data-overflow', JSON.stringify(over));
document.body.setAttribute('data-width', String(vw));})();</script></body>"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A validity study's report (four conditions: the widest results table), with segmentation."""
    out = validity_report(tmp_path_factory)
    stats = pd.read_csv(out / "data" / "statistics.csv", keep_default_na=False, na_values=[""])
    values = pd.read_csv(out / "data" / "participant_values.csv")
    return out, results_table(stats, values)


def _headers(page: str) -> list[str]:
    return [html.unescape(re.sub(r"<[^>]+>", "", h))
            for h in re.findall(r"<th[^>]*>(.*?)</th>", page)]


def test_every_table_fits_a_1280_px_window(report, tmp_path):
    require_tools("chromium")
    out, _ = report
    page = tmp_path / "measured.html"
    page.write_text((out / "report.html").read_text().replace("</body>", _MEASURE))
    r = chromium("--window-size=1280,900", "--dump-dom", page.as_uri())
    body = re.search(r"<body([^>]*)>", r.stdout)
    assert body, r.stderr[-2000:]
    attrs = dict(re.findall(r'(data-[a-z]+)="([^"]*)"', body.group(1)))
    assert int(attrs["data-width"]) > 1200
    assert json.loads(html.unescape(attrs["data-overflow"])) == []


def test_the_printed_pdf_keeps_every_column_of_every_table(report, tmp_path):
    require_tools("chromium", "pdftotext")
    out, res = report
    text = squeeze(pdf_text(print_to_pdf(out / "report.html", tmp_path / "report.pdf")))
    assert "Results:pairedt-tests" in text
    for col in res.columns:                      # the results table's headers ...
        assert squeeze(col) in text, col
    for col in res.columns[3:]:                  # ... and its numbers, the last column's too
        for cell in res[col]:
            assert squeeze(cell) in text, (col, cell)
    headers = _headers((out / "report.html").read_text())
    assert len(headers) > 50
    for h in headers:                            # every header of every table
        assert squeeze(h) in text, h


def test_every_latex_table_compiles_within_the_page_width(report, tmp_path):
    require_tools("pdflatex", "pdftotext")
    require_latex_package("booktabs")
    out, res = report
    tex = sorted((out / "tables").glob("*.tex"))
    assert ({"results.tex", "other_tests.tex", "segmentation_accuracy.tex", "latency.tex"}
            <= {p.name for p in tex})
    for p in tex:
        body = p.read_text()
        assert r"\toprule" in body and r"\bottomrule" in body and r"\resizebox" in body, p.name
    doc = tmp_path / "paper.tex"
    doc.write_text("\n".join([r"\documentclass[a4paper]{article}",
                              *(rf"\usepackage{{{pkg}}}" for pkg in LATEX_PACKAGES),
                              r"\begin{document}",
                              *(rf"\input{{{p.as_posix()}}}\clearpage" for p in tex),
                              r"\end{document}", ""]))
    r = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", doc.name],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    log = (tmp_path / "paper.log").read_text(errors="replace")
    assert r.returncode == 0, log[-3000:]
    assert "Overfull \\hbox" not in log, log[log.index("Overfull \\hbox"):][:600]
    text = squeeze(pdf_text(tmp_path / "paper.pdf"))
    for col in res.columns:                      # LaTeX sets d_z as math: the PDF's text is dz
        assert squeeze(col.replace("d_z", "dz")) in text, col
    for col in res.columns[3:]:                  # every number, "< .001" as set in math
        for cell in res[col]:
            assert squeeze(cell) in text, (col, cell)


def test_a_long_latex_table_breaks_across_pages_with_its_header(tmp_path):
    """A large study's per-participant table (more than LONG_TABLE_ROWS rows) is split into
    parts that each fit a page: it compiles, runs over several pages with its header on each,
    and keeps every row."""
    from analysis.tables import LONG_TABLE_ROWS, to_latex

    require_tools("pdflatex", "pdftotext")
    for pkg in LATEX_PACKAGES:
        require_latex_package(pkg)
    n = 120
    df = pd.DataFrame({"participant": [f"P{i:03d}" for i in range(1, n + 1)],
                       "unassisted": [40.0 + i / 10 for i in range(n)],
                       "assisted": [30.0 + i / 10 for i in range(n)]})
    tex = to_latex(df, caption="Completion time (s) per participant", label="tab:people")
    assert n > LONG_TABLE_ROWS and tex.count(r"\begin{tabular}") == 3
    assert tex.count("(continued)") == 2 and tex.count(r"\label{tab:people}") == 1
    (tmp_path / "people.tex").write_text(tex)
    doc = tmp_path / "paper.tex"
    doc.write_text("\n".join([r"\documentclass[a4paper]{article}",
                              *(rf"\usepackage{{{pkg}}}" for pkg in LATEX_PACKAGES),
                              r"\begin{document}", r"\input{people.tex}", r"\end{document}", ""]))
    r = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", doc.name],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    log = (tmp_path / "paper.log").read_text(errors="replace")
    assert r.returncode == 0, log[-3000:]
    assert "Overfull \\hbox" not in log
    pages = int(re.search(r"Output written on paper\.pdf \((\d+) pages?", log).group(1))
    assert pages >= 2
    text = pdf_text(tmp_path / "paper.pdf")
    assert text.count("participant") >= pages          # the header on every page
    assert all(f"P{i:03d}" in text for i in range(1, n + 1))
