"""The programs the report's print and LaTeX tests use: headless Chromium (Debian's chromium),
pdftotext (poppler-utils) and pdflatex with booktabs (texlive-latex-base,
texlive-latex-recommended). ``make setup`` installs them as root on Debian. Without them a test is
skipped with the reason, except under CI (``CI`` set), where their absence is a failure.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

PACKAGES = {"chromium": "chromium", "pdftotext": "poppler-utils", "pdffonts": "poppler-utils",
            "pdfinfo": "poppler-utils", "pdflatex": "texlive-latex-base",
            "kpsewhich": "texlive-latex-base"}
#: Chromium without a network: these flags keep it from waiting on connection attempts.
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")


def _missing(msg: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(msg)
    pytest.skip(msg)


def require_tools(*tools: str) -> None:
    """Skip (fail under CI) unless every program in ``tools`` is installed."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        pkgs = sorted({PACKAGES.get(t, t) for t in missing})
        _missing(f"{', '.join(missing)} not installed (make setup installs Debian's "
                 f"{', '.join(pkgs)})")


def require_latex_package(name: str) -> None:
    """Skip (fail under CI) unless ``name.sty`` is found by kpsewhich."""
    require_tools("pdflatex", "kpsewhich")
    r = subprocess.run(["kpsewhich", f"{name}.sty"], capture_output=True, text=True, timeout=30)
    if r.returncode != 0 or not r.stdout.strip():
        _missing(f"{name}.sty not installed (make setup installs Debian's "
                 "texlive-latex-recommended)")


def chromium(*args: str, timeout: float = 90) -> subprocess.CompletedProcess:
    """Run headless Chromium with a fresh profile folder and no network."""
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        return subprocess.run(["chromium", *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout)


def print_to_pdf(html: Path, pdf: Path) -> Path:
    """Print ``html`` as Chromium prints it (A4, the page's print style) into ``pdf``."""
    r = chromium("--no-pdf-header-footer", f"--print-to-pdf={pdf}", html.resolve().as_uri())
    assert pdf.is_file() and pdf.stat().st_size > 0, r.stderr[-2000:]
    return pdf


def pdf_text(pdf: Path) -> str:
    r = subprocess.run(["pdftotext", "-enc", "UTF-8", str(pdf), "-"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout


def squeeze(text: str) -> str:
    """Text without whitespace, for comparing cells with extracted PDF text."""
    return re.sub(r"\s+", "", text)
