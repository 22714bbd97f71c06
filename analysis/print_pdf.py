"""``report.pdf``: the report's HTML printed by headless Chromium, ready to print or attach.

The print adds to the page's own print style (:mod:`analysis.render`: A4, smaller type, header
rows repeated) what a printed document needs and a browser does not add by itself:

- no browser header or footer (the date, the title, the ``file://`` address):
  ``--no-pdf-header-footer`` (Chromium 111+; older builds ``--print-to-pdf-no-header``, both
  passed);
- a page number at the foot of every page from the page-margin box of CSS Paged Media
  (``@page { @bottom-center { content: counter(page) } }``, which Chromium lays out from
  version 131);
- no table row, caption or figure split across pages, and no heading left at the foot of a page.

Chromium embeds (subsets of) every font it draws; ``pdffonts`` (poppler-utils) shows it, and
``tests/analysis/test_analysis_report_pdf.py`` checks it. Without Chromium the report has no PDF
and says why (:class:`PdfError`).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

#: Chromium's program names, in the order they are looked for.
CHROMIUM_PROGRAMS: tuple[str, ...] = ("chromium", "chromium-browser", "google-chrome",
                                      "google-chrome-stable")
#: Headless, offline, no first-run work: nothing to wait on.
CHROMIUM_FLAGS: tuple[str, ...] = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-extensions", "--no-pdf-header-footer", "--print-to-pdf-no-header")
#: The print style added to the page's own when it is printed to PDF.
PRINT_STYLE = """<style id="report-pdf">
@page{size:A4;margin:14mm 12mm 16mm 12mm;
@bottom-center{content:counter(page) " / " counter(pages);font-family:sans-serif;font-size:8pt;
color:#555}}
@media print{
tr,th,td,caption,figure,img{break-inside:avoid;page-break-inside:avoid}
thead{display:table-header-group}
h1,h2,h3,h4{break-after:avoid;page-break-after:avoid}
}
</style>"""


class PdfError(RuntimeError):
    """The PDF could not be written; the message is one line saying why."""


def chromium_program() -> str | None:
    """The path of the Chromium found on PATH, or None."""
    for name in CHROMIUM_PROGRAMS:
        path = shutil.which(name)
        if path:
            return path
    return None


def print_html(page: str) -> str:
    """``page`` with :data:`PRINT_STYLE` after its own style (before ``</head>``)."""
    if "</head>" in page:
        return page.replace("</head>", PRINT_STYLE + "</head>", 1)
    return PRINT_STYLE + page


def write_pdf(html: Path, pdf: Path, *, timeout: float = 180) -> Path:
    """Print ``html`` (a self-contained page) to ``pdf`` with :data:`PRINT_STYLE`.

    Raises
    ------
    PdfError
        No Chromium on PATH, or it wrote no PDF.
    """
    program = chromium_program()
    if program is None:
        raise PdfError("report.pdf not written: Chromium is not installed (make setup installs "
                       "Debian's chromium)")
    html, pdf = Path(html), Path(pdf)
    with tempfile.TemporaryDirectory(prefix="report-pdf-") as tmp:
        page = Path(tmp) / "report.html"
        page.write_text(print_html(html.read_text()))
        out = Path(tmp) / "report.pdf"
        try:
            r = subprocess.run([program, *CHROMIUM_FLAGS,
                                f"--user-data-dir={Path(tmp) / 'profile'}", f"--print-to-pdf={out}",
                                page.as_uri()],
                               capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise PdfError("report.pdf not written: Chromium did not finish in "
                           f"{timeout:g} s") from None
        if not out.is_file() or out.stat().st_size == 0:
            last = [ln for ln in (r.stderr or "").splitlines() if ln.strip()][-1:] or ["no message"]
            why = re.sub(r"\s+", " ", last[0])[:200]
            raise PdfError(f"report.pdf not written: Chromium exited {r.returncode} without a PDF "
                           f"({why})")
        pdf.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(out), pdf)
    return pdf
