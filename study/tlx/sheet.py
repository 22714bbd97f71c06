"""The NASA-TLX paper form as a printable PDF (``study tlx sheet=FILE.pdf participant=ID
block=K [study=NAME]``), drawn with matplotlib's PDF backend.

Page 1: the study, participant and block, the form's kind, and the six rating scales of the
NASA TLX paper-and-pencil manual (:data:`study.tlx.scales.SUBSCALES`: title, question, 21 tick
marks, the anchors Low/High, Performance Good/Poor); on paper a rating is (mark count - 1) x 5.
Page 2 (weighted forms): the 15 pairwise comparisons, numbered, each with its left and right
member as ``picks:`` of the paper-form file (:mod:`study.tlx.paper`) lists them,
``[left, right, circled]`` in the printed order: the canonical order of
:data:`~study.tlx.scales.PAIRS` (the order ``study tlx template=true`` lists). The raw TLX has
no comparisons; a score-only form has the scales for the participant and a box for the block's
score, worked out by the experimenter. Both pages end in a line for the initials of whoever
types the sheet in. The PDF is owner-only (0600); an existing file is refused unless
``overwrite``.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec
from study.tlx.scales import BY_KEY, PAIRS, SUBSCALES, TlxError

#: The marks of a rating scale on paper (0-100 in steps of 5).
N_MARKS = 21


def sheet_pairs(spec: TlxFormSpec = DEFAULT_FORM) -> list[tuple[str, str]]:
    """The comparisons as printed, ``(left, right)`` in order (none for the raw TLX or a
    score-only form)."""
    return list(PAIRS) if spec.has_picks else []


def _kind(spec: TlxFormSpec) -> str:
    if not spec.per_scale:
        return (f"Form {spec.id}: score only (the experimenter types in the block's "
                f"{spec.workload_measure})")
    if not spec.has_picks:
        return f"Form {spec.id}: raw TLX (the six ratings; no pairwise comparisons)."
    return f"Form {spec.id}: weighted TLX (six ratings here, 15 pairwise comparisons overleaf)."


def write_sheet(path: str | os.PathLike, *, participant: str, block: int,
                study: Optional[str] = None, spec: TlxFormSpec = DEFAULT_FORM,
                overwrite: bool = False) -> Path:
    """Write the paper form of ``spec`` for one participant's block as a PDF.

    Parameters
    ----------
    path : path-like
        The PDF to write (refused when it exists, unless ``overwrite``).
    participant, block, study
        Printed in the header of every page.
    spec : TlxFormSpec
        The study's NASA-TLX form (``protocol.tlx``).
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    out = Path(path)
    if out.exists() and not overwrite:
        raise TlxError(f"{out} exists; give overwrite=true to replace it")
    if not out.parent.is_dir():
        raise TlxError(f"{out.parent} is not a folder")
    head = (f"NASA-TLX   study: {study or '____________'}   participant: {participant}   "
            f"block: {block}")
    initials = "Entered by (initials): ________      entry 1 / 2 (circle)      date: __________"

    def page(title: str):
        fig = Figure(figsize=(8.27, 11.69))          # A4, portrait
        fig.text(0.07, 0.955, head, fontsize=12, weight="bold")
        fig.text(0.07, 0.93, title, fontsize=10)
        fig.text(0.07, 0.035, initials, fontsize=9)
        return fig

    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        with os.fdopen(fd, "wb") as fh, PdfPages(fh) as pdf:
            fig = page(_kind(spec))
            fig.text(0.07, 0.905, "Mark each scale with a cross on one tick, for the task you "
                     "just did.", fontsize=9, style="italic")
            top, gap = 0.86, 0.135
            for i, s in enumerate(SUBSCALES):
                y = top - i * gap
                fig.text(0.07, y, s.name, fontsize=12, weight="bold")
                fig.text(0.30, y, s.question, fontsize=10)
                ax = fig.add_axes((0.12, y - 0.075, 0.76, 0.05))
                ax.set_xlim(-0.5, N_MARKS - 0.5)
                ax.set_ylim(0, 1)
                ax.axis("off")
                ax.plot([0, N_MARKS - 1], [0.2, 0.2], color="black", lw=1.2)
                for m in range(N_MARKS):
                    h = 0.95 if m == (N_MARKS - 1) // 2 else 0.7
                    ax.plot([m, m], [0.2, h], color="black", lw=1.0)
                fig.text(0.115, y - 0.095, s.low, fontsize=10, ha="center")
                fig.text(0.885, y - 0.095, s.high, fontsize=10, ha="center")
            if not spec.per_scale:
                fig.text(0.07, 0.075, f"Block {spec.workload_name} (experimenter): ________",
                         fontsize=11)
            pdf.savefig(fig)
            pairs = sheet_pairs(spec)
            if pairs:
                fig = page("Pairwise comparisons: in each pair, circle the one that contributed "
                           "more to the workload of the task.")
                for i, (left, right) in enumerate(pairs, start=1):
                    y = 0.88 - (i - 1) * 0.054
                    fig.text(0.10, y, f"{i:>2}.", fontsize=12, ha="right")
                    fig.text(0.30, y, BY_KEY[left].name, fontsize=12, ha="center")
                    fig.text(0.50, y, "or", fontsize=10, ha="center", color="0.4")
                    fig.text(0.70, y, BY_KEY[right].name, fontsize=12, ha="center")
                pdf.savefig(fig)
        os.chmod(tmp, 0o600)
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out
