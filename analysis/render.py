"""A report as a list of blocks, rendered to Markdown and to one self-contained HTML page.

The report is assembled once, as blocks (headings, paragraphs, lists, tables, figures), and each
renderer walks the same list, so report.md and report.html cannot say different things. The HTML
embeds figures as base64 PNG and carries its own style sheet: it opens anywhere, offline.
"""
from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field

import pandas as pd

from .tables import _cells, is_numeric_column, to_markdown


@dataclass
class Heading:
    text: str
    level: int = 2


@dataclass
class Paragraph:
    text: str


@dataclass
class Bullets:
    items: list[str]


@dataclass
class Table:
    df: pd.DataFrame
    caption: str = ""
    digits: int | dict = 2
    files: list[str] = field(default_factory=list)


@dataclass
class Image:
    path: str  # relative to the report folder (PNG)
    caption: str
    png: bytes = b""
    files: list[str] = field(default_factory=list)


Block = Heading | Paragraph | Bullets | Table | Image


def _files_note(files: list[str]) -> str:
    return ("Files: " + ", ".join(f"`{f}`" for f in files)) if files else ""


def to_markdown_doc(blocks: list[Block]) -> str:
    out = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text + "\n")
        elif isinstance(b, Paragraph):
            out.append(b.text + "\n")
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {i}" for i in b.items) + "\n")
        elif isinstance(b, Table):
            if b.caption:
                out.append(f"*{b.caption}*\n")
            out.append(to_markdown(b.df, b.digits))
            if b.files:
                out.append(_files_note(b.files) + "\n")
        elif isinstance(b, Image):
            out.append(f"![{b.caption}]({b.path})\n\n*{b.caption}*" +
                       (f" ({_files_note(b.files)})" if b.files else "") + "\n")
    return "\n".join(out)


#: The page's style: tables fit a 1280 px window and an A4 page (text cells wrap, number cells
#: do not; a table wider than the text scrolls on screen rather than being cut), and print
#: without loss (smaller type, rows kept whole, headers repeated on each page).
_STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;\
max-width:72rem;margin:2rem auto;
padding:0 1rem;line-height:1.45;color:#222}
.table-wrap{max-width:100%;overflow-x:auto;margin:.5rem 0 1rem}
table{border-collapse:collapse;font-size:.85rem}
th,td{padding:.2rem .5rem;border-bottom:1px solid #ddd;vertical-align:top}
td{overflow-wrap:anywhere}
thead th{border-bottom:2px solid #444;text-align:left;white-space:nowrap}
th.num,td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
caption{caption-side:top;text-align:left;font-style:italic;padding-bottom:.3rem}
figure{margin:1rem 0} figure img{max-width:100%} figcaption{font-style:italic;font-size:.9rem}
code{background:#f4f4f4;padding:0 .2rem;overflow-wrap:anywhere} .files{font-size:.8rem;color:#555}
@page{size:A4;margin:12mm}
@media print{
body{max-width:none;margin:0;padding:0;font-size:9pt}
.table-wrap{overflow:visible}
table{font-size:7pt;page-break-inside:auto} th,td{padding:.1rem .25rem}
thead{display:table-header-group} tr,figure{break-inside:avoid}
figure img{max-height:120mm}
}
"""


_ITALIC = re.compile(r"(?<![*\w])\*(?![*\s])([^*]+?)(?<!\s)\*(?![*\w])")


def _inline(text: str) -> str:
    """Escape text, keeping `code` spans, **bold** and *italic* of the Markdown source."""
    parts = html.escape(text).split("`")
    s = "".join(f"<code>{p}</code>" if i % 2 else _ITALIC.sub(r"<em>\1</em>", p)
                for i, p in enumerate(parts))
    bold = s.split("**")
    return "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(bold))


_NUM = ' class="num"'


def _table_html(t: Table) -> str:
    df = t.df
    num = [is_numeric_column(df[c]) for c in df.columns]
    rows = ["<div class=\"table-wrap\"><table>"]
    if t.caption:
        rows.append(f"<caption>{_inline(t.caption)}</caption>")
    head = "".join(f"<th{_NUM if n else ''}>{html.escape(str(c))}</th>"
                   for c, n in zip(df.columns, num))
    rows.append(f"<thead><tr>{head}</tr></thead><tbody>")
    for r in _cells(df, t.digits):
        rows.append("<tr>" + "".join(f"<td class=\"{'num' if n else ''}\">{html.escape(v)}</td>"
                                     for v, n in zip(r, num))
                    + "</tr>")
    rows.append("</tbody></table></div>")
    if t.files:
        rows.append(f"<p class=\"files\">{_inline(_files_note(t.files))}</p>")
    return "\n".join(rows)


def to_html_doc(blocks: list[Block], title: str) -> str:
    out = ["<!DOCTYPE html>", "<html lang=\"en\"><head><meta charset=\"utf-8\">",
           f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{_inline(b.text)}</h{b.level}>")
        elif isinstance(b, Paragraph):
            out.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            out.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Table):
            out.append(_table_html(b))
        elif isinstance(b, Image):
            data = base64.b64encode(b.png).decode("ascii")
            out.append(f"<figure><img alt=\"{html.escape(b.caption)}\" "
                       f"src=\"data:image/png;base64,{data}\">"
                       f"<figcaption>{_inline(b.caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
