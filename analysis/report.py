"""``write_report``: a study's tidy tables in, a complete report folder out.

The folder holds ``report.md``, a self-contained ``report.html`` (figures embedded), ``figures/``
(PNG and PDF), ``tables/`` (booktabs LaTeX), ``data/`` (the tidy CSV tables every number came
from) and ``manifest.json`` (the files written, so a later ``overwrite=True`` removes exactly
those). The report opens with its provenance and with what was excluded and why; missing data
(a participant without TLX, an aborted trial, a single condition) is reported, never fatal.

An existing, non-empty report folder is never overwritten silently: without ``overwrite=True``
:func:`write_report` raises ``FileExistsError`` naming the path. The new report is built in a
temporary folder beside the target (``.NAME.stage-HOST-PID-...``, :mod:`analysis.output_folder`)
and moved in only when complete, so a failure leaves the old report as it was; staging that a
killed run left behind is removed by the next one, and is never taken for a report.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np
import pandas as pd

from contracts.files import POWER_DIR   # study power's folder: not the report's, kept by it
from contracts.tlx_form import TlxFormSpec

from . import figures, labels, methods, stats, tables, units
from .brief import brief_sentences, families_sentence
from .compare import Analysis, analyse
from .output_folder import holds_output, new_stage, remove_stale_stages
from .settings import AnalysisSettings, declared_exclusions
from .render import Bullets, Heading, Image, Paragraph, Table, to_html_doc, to_markdown_doc
from .results_table import LATEX_HEADERS, other_tests_table, results_table
from .schema import TLX_SCALES, tlx_form_of, validate_tlx, validate_trials

MANIFEST = "manifest.json"
MANIFEST_SCHEMA = "assistance-study/report"
MANIFEST_VERSION = 1
#: Above this many participants, per-participant tables show only their "All" row in the report
#: text (the full tables are in data/ and tables/).
MAX_ROWS_INLINE = 40
#: Provenance items shown first, in this order; other keys of ``provenance`` follow.
PROVENANCE_KEYS = ("study", "protocol", "code_version", "segmenter_model")

#: Segmentation metrics of the report's Table I (the seed's columns); the others go in a second
#: table, so that each prints within the page.
TABLE_I_METRICS: tuple[str, ...] = ("accuracy", "edit", "f1_10", "f1_25", "f1_50")


def _declared(exclusions) -> pd.DataFrame:
    """Exclusions the caller declares (e.g. a withdrawn participant): rows with ``participant`` and
    ``reason`` and optionally ``condition``, ``block``, ``trial``."""
    if exclusions is None:
        return pd.DataFrame(columns=["participant", "condition", "block", "trial", "reason"])
    df = pd.DataFrame(list(exclusions) if not isinstance(exclusions, pd.DataFrame) else exclusions)
    for c in ("participant", "reason"):
        if c not in df.columns or df[c].isna().any() or (df[c].astype(str).str.strip() == "").any():
            raise ValueError(f"declared exclusions need a {c!r} on every row")
    for c in ("condition", "block", "trial"):
        if c not in df.columns:
            df[c] = None
    return df[["participant", "condition", "block", "trial", "reason"]]


def _apply_declared(trials, tlx, declared: pd.DataFrame):
    keep_t = pd.Series(True, index=trials.index)
    keep_f = pd.Series(True, index=tlx.index) if tlx is not None else None
    rows = []
    for d in declared.itertuples(index=False):
        m = trials["participant"] == str(d.participant)
        mf = (tlx["participant"] == str(d.participant)) if tlx is not None else None
        for col in ("condition", "block", "trial"):
            val = getattr(d, col)
            if val is not None and not (isinstance(val, float) and np.isnan(val)):
                m &= trials[col].astype(str) == str(val)
                if mf is not None and col in tlx.columns:
                    mf &= tlx[col].astype(str) == str(val)
        keep_t &= ~m
        if mf is not None and pd.isna(d.trial if d.trial is not None else np.nan):
            keep_f &= ~mf
        rows.append(dict(participant=d.participant, condition=d.condition or "",
                         block=d.block if d.block is not None else "",
                         trial=d.trial if d.trial is not None else "", measure="all",
                         reason=f"declared: {d.reason} ({int(m.sum())} trials"
                                + (f", {int(mf.sum())} TLX forms)" if mf is not None else ")")))
    return trials[keep_t], (tlx[keep_f] if tlx is not None else None), units.exclusions_frame(rows)


def _people(trials: pd.DataFrame) -> str:
    per = trials.groupby("participant")["synthetic"].all()
    n, syn = len(per), int(per.sum())
    if n == 0:
        return "0"
    if syn == n:
        return f"{n} (synthetic)"
    if syn == 0:
        return f"{n} (people)"
    return f"{n} ({n - syn} people, {syn} synthetic)"


def _fmt(x, d=2):
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{d}f}"


class _Writer:
    """Collects the files of one report in a staging folder and the blocks of its text."""

    def __init__(self, root: Path):
        self.root = root
        self.files: list[str] = []
        self.blocks: list = []
        for sub in ("figures", "tables", "data"):
            (root / sub).mkdir(mode=0o700, parents=True, exist_ok=True)

    def csv(self, df: pd.DataFrame, name: str) -> str:
        """Write ``data/<name>.csv`` (counts as integers); returns its path in the report."""
        rel = f"data/{name}.csv"
        if rel in self.files:
            raise RuntimeError(f"report bug: {rel} written twice")
        tables.to_csv(labels.integer_counts(df), self.root / rel)
        self.files.append(rel)
        return rel

    def table(self, df: pd.DataFrame, name: str, caption: str, digits=2,
              inline: pd.DataFrame | None = None, latex: bool = True, csv: bool = True, *,
              shown: pd.DataFrame | None = None, headers: dict | None = None,
              data: str | None = None, latex_headers: dict | None = None) -> None:
        """A table in the text, its CSV in data/ and its LaTeX in tables/.

        ``df`` is the tidy table written to ``data/<name>.csv`` (``csv=False``: already written,
        as ``data`` or ``data/<name>.csv``). ``shown`` is what a reader sees (default ``df``), in
        full in the LaTeX and as ``inline`` (its first rows, default all) in the text; both are
        relabelled (:func:`analysis.labels.present`, ``headers`` over its labels)."""
        files = [self.csv(df, name) if csv else (data or f"data/{name}.csv")]
        full = labels.present(df if shown is None else shown, headers)
        text = full if inline is None else labels.present(inline, headers)
        dg = labels.relabel_digits(digits, headers)
        if latex:
            rel = f"tables/{name}.tex"
            (self.root / rel).write_text(tables.to_latex(full, caption=caption, label=f"tab:{name}",
                                                         digits=dg, headers=latex_headers))
            self.files.append(rel)
            files.append(rel)
        self.blocks.append(Table(text, caption, dg, files))

    def figure(self, fig, name: str, caption: str | None = None) -> None:
        """A figure (a Figure with ``caption``, or a :class:`analysis.figures.Drawn`, which brings
        its own) in figures/ and in the text."""
        if isinstance(fig, figures.Drawn):
            fig, caption = fig.figure, caption or fig.caption
        png, pdf, data = figures.save_figure(fig, self.root / "figures" / name)
        rels = [f"figures/{name}.png", f"figures/{name}.pdf"]
        self.files += rels
        self.blocks.append(Image(rels[0], caption, data, rels))

    def add(self, *blocks) -> None:
        self.blocks.extend(blocks)


def _exclusion_blocks(w: _Writer, a: Analysis, declared_rows: pd.DataFrame) -> None:
    d = a.design
    w.add(Heading("What was excluded and why"))
    items = []
    if d["phase"] is not None:
        items.append(f"{d['familiarisation_excluded']} familiarisation trials: excluded by design "
                     f"(the analysis uses {d['phase']} trials only).")
    items.append(f"Unit of analysis: each participant's mean per condition; {d['trials_used']} "
                 f"successful {d['phase'] or ''} trials feed completion time.")
    excl = a.exclusions
    if len(excl):
        counts = (excl.assign(kind=excl["reason"].astype(str).str.split(";").str[0]
                              .str.replace(r"\(.*\)", "", regex=True).str.strip())
                  .groupby("kind")
                  .agg(rows=("reason", "size"), participants=("participant", "nunique")))
        for kind, r in counts.iterrows():
            items.append(f"{kind}: {r['rows']} row(s), {r['participants']} participant(s).")
    else:
        items.append("Nothing else was excluded.")
    w.add(Bullets(items))
    if len(excl):
        show = excl if len(excl) <= MAX_ROWS_INLINE else excl.head(MAX_ROWS_INLINE)
        cap = "Exclusions" + ("" if len(excl) <= MAX_ROWS_INLINE else
                              f" (first {MAX_ROWS_INLINE} of {len(excl)} rows; all in "
                              "data/exclusions.csv)")
        w.table(excl, "exclusions", cap, inline=show, latex=False)
    else:
        w.csv(excl, "exclusions")


def _participant_table(w: _Writer, df: pd.DataFrame, name: str, caption: str, empty: str) -> None:
    """A per-participant table (seed Tables III and IV), or the sentence ``empty`` when no
    participant has a value."""
    if not (df["participant"] != tables.ALL).any():
        w.add(Paragraph(empty))
        return
    n_all = df.attrs.get("n_all", 0)
    cap = f"{caption}; All = mean of the {n_all} participant means with every condition"
    inline = None if len(df) - 1 <= MAX_ROWS_INLINE else df[df["participant"] == tables.ALL]
    if inline is not None:
        cap += f" ({len(df) - 1} participants: All row shown, every row in data/{name}.csv)"
    w.table(df, name, cap, inline=inline)


def _summary_shown(summary: pd.DataFrame) -> pd.DataFrame:
    """A summary table (measure, label, unit, condition, n, mean, sd) as a reader sees it: the
    measure with its unit, the condition, n, M, SD."""
    out = summary[["measure", "condition", "n", "mean", "sd"]].copy()
    out["measure"] = out["measure"].map(labels.measure_heading)
    return out


def _stat_rows(a: Analysis, **where) -> pd.DataFrame:
    s = a.statistics
    for k, v in where.items():
        s = s[s[k].isin(v if isinstance(v, (list, tuple, set)) else [v])]
    return s


def _results_blocks(w: _Writer, a: Analysis, caveats: list[str]) -> None:
    w.add(Heading("Results in brief"))
    if not a.design["comparisons"]:
        held = (f"hold only the condition(s) {', '.join(a.design['conditions'])}"
                if a.design["conditions"]
                else "are none")
        w.add(Paragraph(f"No paired comparison is possible: the {a.design['phase'] or ''} trials "
                        f"{held}. Tables show what there is."))
        if caveats:
            w.add(Paragraph(" ".join(caveats)))
        return
    items = brief_sentences(a.statistics, a.design["comparisons"],
                            measures=a.settings.primary_outcomes, settings=a.settings)
    t_ct = _stat_rows(a, test="paired_t", outcome="completion_time_s")
    n = a.design["n_primary"] or (int(t_ct["n"].max()) if len(t_ct) else 0)
    if n >= 2:
        dz = stats.sensitivity_power(n)
        items.append(f"Sensitivity: with n = {n} pairs, a two-sided paired t-test at alpha = .05 "
                     f"has 80% power only for |d_z| >= {dz:.2f}.")
    w.add(Paragraph(families_sentence(a.design["comparisons"],
                                      workload="raw TLX" if a.design.get("workload") == "raw_tlx"
                                      else "WWL") + " Each sentence names its comparison."),
          Bullets(items or ["No test could be computed (see the exclusions)."]))
    if caveats:
        w.add(Paragraph("**Synthetic participants.** " + " ".join(caveats)))


def _accuracy_blocks(w: _Writer, acc: pd.DataFrame) -> None:
    """Seed Table I (accuracy, edit, F1) and the transition scores, as M (SD) over sequences."""
    w.csv(acc, "segmentation_per_sequence")
    by = [c for c in ("method", "decoding", "split") if c in acc.columns] or ["split"]
    table = tables.accuracy_table(acc, by=by)
    metrics = [c[:-5] for c in table.columns if c.endswith("_mean")]
    first = [m for m in TABLE_I_METRICS if m in metrics]
    rest = [m for m in metrics if m not in first]
    over = f"M (SD) over sequences per {' x '.join(by)}"
    names = {m: labels.SEGMENTATION_LABELS.get(m, m) for m in metrics}
    w.table(table, "segmentation_accuracy",
            shown=tables.mean_sd_table(table, first or metrics, names),
            caption=f"Segmentation of held-out and training demonstrations (seed Table I): {over}")
    if first and rest:
        w.table(table, "segmentation_transitions", csv=False, data="data/segmentation_accuracy.csv",
                shown=tables.mean_sd_table(table, rest, names),
                caption=f"Transitions found within the evaluation's tolerance: {over}")


def _closed_loop_shown(summary: pd.DataFrame) -> pd.DataFrame:
    out = summary.copy()
    out["metric"] = out["metric"].map(lambda m: labels.CLOSED_LOOP_LABELS.get(m, m))
    return out


def _segmentation_blocks(w: _Writer, seg: Mapping) -> None:
    w.add(Heading("Segmentation"))
    if seg.get("model"):
        w.add(Paragraph(f"Segmenter model: `{seg['model']}`."))
    if seg.get("accuracy") is not None and len(seg["accuracy"]):
        _accuracy_blocks(w, seg["accuracy"])
    if seg.get("closed_loop") is not None and len(seg["closed_loop"]):
        cl = seg["closed_loop"]
        w.csv(cl, "closed_loop_per_trial")
        num = [c for c in cl.columns
               if pd.api.types.is_numeric_dtype(cl[c]) and c not in ("trial", "block", "attempt")]
        summ = pd.DataFrame([dict(metric=c, n=int(cl[c].notna().sum()), mean=float(cl[c].mean()),
                                  sd=float(cl[c].std(ddof=1))) for c in num])
        w.table(summ, "closed_loop", "Closed loop, over the study's assisted trials: M and SD per "
                "trial (n = trials with a value)", digits=3, shown=_closed_loop_shown(summ),
                headers={"metric": "Measure", "n": "Trials"})
    left = seg.get("closed_loop_left_out")
    if left is not None and len(left):
        w.csv(left, "closed_loop_left_out")
        w.table(left, "closed_loop_left_out", "Trial files left out of the closed-loop measures, "
                "and why (they failed the check against the SHA-256 their rows recorded)",
                csv=False)
    if seg.get("latency") is not None and len(seg["latency"]):
        lat = seg["latency"]
        w.csv(tables.latency_long(lat), "latency_per_frame")
        w.table(tables.latency_table(lat), "latency", "Online time per frame by module (ms; seed "
                "Table II), streaming held-out demonstrations (study evaluate)", digits=2)
        w.figure(figures.latency_figure(lat), "latency", "Online segmentation time per frame, by "
                 "module, streaming held-out demonstrations")
    live = seg.get("live_latency")
    if live is not None and len(live):
        live = live.drop(columns=[c for c in ("trial_id",) if c in live.columns])
        w.csv(tables.latency_long(live), "live_latency_per_frame")
        offline = seg.get("latency") is not None and len(seg["latency"])
        w.table(tables.latency_table(live), "live_latency", "Online time per frame by module (ms), "
                "in the study's own assisted trials (the segmenter ran beside the simulation)"
                + ("" if offline else "; no offline evaluation (study evaluate) was found"),
                digits=2)
        if not offline:
            w.figure(figures.latency_figure(live), "live_latency", "Online segmentation time per "
                     "frame, by module, in the study's own assisted trials")
    tl = seg.get("timeline")
    if tl is not None:
        w.figure(figures.segmentation_timeline(tl["truth"], tl["predicted"], tl["times"],
                                               list(tl["segments"]), title=tl.get("title")),
                 "segmentation_timeline",
                 tl.get("title") or "A demonstration: ground truth above prediction")


def write_report(out_dir: str | Path, trials: pd.DataFrame, tlx: pd.DataFrame | None,
                 provenance: Mapping, segmentation: Mapping | None = None,
                 exclusions: pd.DataFrame | Iterable[Mapping] | None = None, *,
                 overwrite: bool = False, phase: str | None = "test", mixed: bool = True,
                 power_section: list | None = None, protocol: Mapping | None = None,
                 tlx_form: TlxFormSpec | Mapping | None = None,
                 software: Mapping[str, str] | None = None,
                 mixed_inference: str = stats.DEFAULT_MIXED_INFERENCE,
                 mixed_random: str = stats.DEFAULT_MIXED_RANDOM, pdf: bool = False) -> Path:
    """Write the report of a study into ``out_dir`` and return the path of ``report.md``.

    Parameters
    ----------
    out_dir : path-like
        The report folder. Without ``overwrite`` a non-empty folder raises ``FileExistsError``
        (its ``power/`` folder, ``study power``'s, does not count and is kept).
    trials, tlx : DataFrame
        Tidy tables (``schema.TRIAL_COLUMNS`` / ``TLX_COLUMNS``; validated here, a bad row raises
        ``SchemaError``); ``tlx`` may be None or empty.
    provenance : mapping
        At least ``protocol``, ``code_version``, ``segmenter_model`` (shown as "not recorded"
        when absent); other keys are listed too.
    segmentation : mapping, optional
        ``model`` (str); ``accuracy`` (one row per sequence: ``split`` + metric columns);
        ``latency`` (per-frame module times in s of the offline evaluation, wide or
        ``module``/``time_s``); ``live_latency`` (the same, in the study's own assisted trials);
        ``closed_loop`` (per assisted trial); ``closed_loop_left_out``; ``timeline`` (dict of
        ``truth``, ``predicted``, ``times``, ``segments`` [, ``title``]).
    exclusions : DataFrame or iterable of mappings, optional
        Declared exclusions (``participant``, ``reason`` [, ``condition``, ``block``,
        ``trial``]), removed before the analysis and listed.
    overwrite : bool
        Replace the files of an existing report.
    phase : str or None
        The phase analysed (None: every phase).
    mixed : bool
        Fit the mixed model.
    power_section : list, optional
        Blocks of ``study power``'s analysis (``analysis.power_report.load_section``), shown
        after the sensitivity power.
    protocol : mapping, optional
        The study's protocol as its sessions stored it (blocks, counterbalancing, ``tlx``), for
        the methods; without it the methods read the design from the trials table.
    tlx_form : TlxFormSpec or mapping, optional
        The study's NASA-TLX form (default: the protocol's ``tlx``, else the manual's form).
    software : mapping, optional
        Software name -> version for the methods (default: the versions installed here).
    mixed_inference, mixed_random : str
        How the mixed model's condition effect is tested and its random structure
        (:data:`analysis.stats.MIXED_INFERENCE`, :data:`analysis.stats.MIXED_RANDOM`).
    pdf : bool
        Also write ``report.pdf``, the HTML printed by headless Chromium
        (:func:`analysis.print_pdf.write_pdf`: no browser header or footer, page numbers, rows
        kept whole, fonts embedded); ``analysis.print_pdf.PdfError`` when it cannot be, and then
        nothing is written.

    The analysis's settings (:class:`analysis.settings.AnalysisSettings`: phase, mixed model,
    TLX form, declared exclusions) are made here once and passed, as ``Analysis.settings``, to
    every sentence, table and caption.

    Returns
    -------
    Path
        ``out_dir / "report.md"``.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise FileExistsError(f"{out_dir} exists and is not a folder")
    if out_dir.is_dir() and holds_output(out_dir, keep=(POWER_DIR,)) and not overwrite:
        first = out_dir / "report.md" if (out_dir / "report.md").exists() else out_dir
        raise FileExistsError(f"{first} already exists; pass overwrite=True to replace the report "
                              f"in {out_dir}")
    trials = validate_trials(trials)
    tlx = validate_tlx(tlx) if tlx is not None and len(tlx) else None
    declared = _declared(exclusions)
    people = _people(trials)
    trials, tlx, declared_rows = _apply_declared(trials, tlx, declared)
    if tlx_form is None and protocol:
        tlx_form = protocol.get("tlx")
    if tlx_form is None and tlx is not None:   # an imported study: the form its rows name
        tlx_form = tlx_form_of(tlx)
    settings = AnalysisSettings(phase=phase, mixed=mixed, mixed_inference=mixed_inference,
                                mixed_random=mixed_random, tlx_form=methods.as_tlx_form(tlx_form),
                                exclusions=declared_exclusions(declared.itertuples(index=False)))
    a = analyse(trials, tlx, settings)
    a.design["workload"] = settings.workload
    if len(declared_rows):
        a.exclusions = pd.concat([declared_rows, a.exclusions], ignore_index=True)
    context = dict(protocol=protocol, software=software)

    remove_stale_stages(out_dir.parent, out_dir.name)
    stage = new_stage(out_dir)
    try:
        w = _Writer(stage)
        _build(w, a, trials, tlx, provenance, segmentation, declared_rows, people, power_section,
               context)
        study = str(provenance.get("study")
                    or (trials["study"].iloc[0] if len(trials) else "study"))
        (stage / "report.md").write_text(to_markdown_doc(w.blocks))
        (stage / "report.html").write_text(to_html_doc(w.blocks, f"Study report: {study}"))
        w.files += ["report.md", "report.html"]
        if pdf:
            from .print_pdf import write_pdf

            write_pdf(stage / "report.html", stage / "report.pdf")
            w.files.append("report.pdf")
        manifest = dict(schema=MANIFEST_SCHEMA, version=MANIFEST_VERSION,
                        files=sorted(w.files + [MANIFEST]),
                        provenance={k: str(v) for k, v in provenance.items()})
        (stage / MANIFEST).write_text(json.dumps(manifest, indent=1))
        _install(stage, out_dir, manifest["files"])
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out_dir / "report.md"


def _install(stage: Path, out_dir: Path, files: list[str]) -> None:
    """Replace the previous report's files (those its manifest lists) with the staged ones."""
    out_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
    old = out_dir / MANIFEST
    if old.exists():
        try:
            previous = json.loads(old.read_text()).get("files", [])
        except (OSError, ValueError):
            previous = []
        for f in previous:
            p = (out_dir / f)
            if f not in files and p.is_file() and out_dir.resolve() in p.resolve().parents:
                p.unlink()
    for f in files:
        dest = out_dir / f
        dest.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        os.replace(stage / f, dest)


def _build(w: _Writer, a: Analysis, trials, tlx, provenance: Mapping, segmentation, declared_rows,
           people: str, power_section: list | None = None, context: Mapping | None = None) -> None:
    d = a.design
    context = context or {}
    study = provenance.get("study") or (trials["study"].iloc[0] if len(trials) else "")
    w.add(Heading(f"Study report: {study}", 1), Heading("Provenance"))
    prov = {k: provenance.get(k) for k in PROVENANCE_KEYS}
    prov["study"] = study
    prov.update({k: v for k, v in provenance.items() if k not in PROVENANCE_KEYS})
    prov["participants"] = people + (f"; {trials['participant'].nunique()} after "
                                     "declared exclusions"
                                     if len(declared_rows) else "")
    prov["conditions"] = ", ".join(d["conditions"]) or "none"
    prov["condition orders"] = "; ".join(f"{k}: {v}" for k, v in d["orders"].items()) or "none"
    prov["trials"] = (f"{d['trials_total']} "
                      f"({', '.join(f'{k} {v}' for k, v in d['outcomes'].items())} in the "
                      "analysed phase)")
    prov["NASA-TLX forms"] = str(d["tlx_forms"])
    prov_df = pd.DataFrame({"item": list(prov),
                            "value": [("not recorded" if v in (None, "") else str(v))
                                      for v in prov.values()]})
    w.table(prov_df, "provenance", "Provenance", latex=False)
    _exclusion_blocks(w, a, declared_rows)

    settings = a.settings
    caveats = methods.synthetic_caveats(trials, tlx, settings.tlx_form)
    tlx_caveat = [c for c in caveats if "NASA-TLX" in c]
    w.add(Heading("Methods"))
    code_version = provenance.get("code_version")
    for text in methods.methods_paragraphs(trials, conditions=d["conditions"], settings=settings,
                                           protocol=context.get("protocol"),
                                           has_tlx=tlx is not None, statistics=a.statistics,
                                           code_version=str(code_version) if code_version else None,
                                           versions=context.get("software")):
        w.add(Paragraph(text))
    if caveats:
        w.add(Paragraph("**Limits of synthetic participants.** " + " ".join(caveats)))
    _results_blocks(w, a, caveats)

    # tidy sources
    w.csv(trials, "trials")
    if tlx is not None:
        w.csv(tlx, "tlx")
    w.csv(a.values, "participant_values")
    w.csv(a.statistics, "statistics")
    w.csv(a.power, "power")

    w.add(Heading("Completion time"))
    ct = tables.condition_table(a.values, measure="completion_time_s")
    _participant_table(w, ct, "completion_time", "Completion time (s), mean of successful test "
                                                 "trials per participant (seed Table III)",
                       "No successful trial in the analysed phase, so no completion times: no "
                       "table or figure (the success rates below say what happened).")
    if (a.values["measure"] == "completion_time_s").any():
        w.figure(figures.paired_figure(a.values, "completion_time_s", reference=settings.reference,
                                       confidence=settings.confidence), "completion_time")
    if ((trials["outcome"] == "success") & trials["completion_time_s"].notna()).any():
        w.figure(figures.learning_curve_figure(trials, confidence=settings.confidence),
                 "learning_curves")

    w.add(Heading("Success rate"))
    w.table(tables.success_table(trials, d["phase"]), "success_rate",
            "Trials by outcome per condition; success rate = successes / (successes + failures); "
            "aborted trials are left out of the rate", digits=3)

    w.add(Heading("Workload (NASA-TLX)"))
    if tlx is None or not any(m in set(a.values["measure"]) for m in units.TLX_MEASURES):
        w.add(Paragraph("No NASA-TLX forms: no workload tables or tests."))
    else:
        if tlx_caveat:
            w.add(Paragraph("**Synthetic forms.** " + " ".join(tlx_caveat)))
        form = settings.tlx_form
        w.add(Paragraph(f"The workload figures are the {form.description().workload_name} of each "
                        f"block's form (NASA-TLX form `{form.id}`; Methods describes it)."))
        main = a.design.get("workload", "wwl")
        if main == "wwl":
            _participant_table(w, tables.condition_table(a.values, measure="wwl"), "wwl",
                               "NASA-TLX weighted workload per participant (seed Table IV)",
                               "No NASA-TLX form has a weighted workload: no table.")
        summary = tables.tlx_summary_table(tlx)
        w.table(summary, "tlx_summary", "NASA-TLX per condition: mean and SD over participants",
                shown=_summary_shown(summary))
        present = units.tlx_measures_present(tlx)
        for m in [m for m in ["raw_tlx", *TLX_SCALES] if m in present]:
            _participant_table(w, tables.condition_table(a.values, measure=m),
                               f"tlx_{m}" if m != "raw_tlx" else m,
                               f"{units.measure_label(m)} per participant",
                               "No NASA-TLX form has a value of "
                               f"{units.measure_label(m)}: no table.")
        if (a.values["measure"] == main).any():
            w.figure(figures.paired_figure(a.values, main, reference=settings.reference,
                                           confidence=settings.confidence), main)
        if form.per_scale:
            w.figure(figures.tlx_figure(a.values[a.values["measure"].isin(list(units.TLX_MEASURES))],
                                        confidence=settings.confidence), "tlx")

    sec = tables.secondary_table(trials, d["phase"])
    w.add(Heading("Secondary outcomes"))
    if len(sec):
        w.table(sec, "secondary",
                "Secondary outcomes per condition: mean and SD of participant means", digits=3,
                shown=_summary_shown(sec))
    else:
        w.add(Paragraph("The trials table has no secondary outcome columns (drops, regrasps, "
                        "grasp_orientation_error_rad, path_length_m)."))

    _statistics_blocks(w, a, caveats)
    w.add(Heading("Sensitivity power"))
    w.table(a.power, "power", csv=False, caption="Smallest d_z detectable with the stated power "
            "(two-sided paired t-test)", digits=3)
    if power_section:
        w.add(*power_section)

    if segmentation:
        _segmentation_blocks(w, segmentation)
    w.add(Heading("References"), Bullets(list(methods.REFERENCES)))
    w.add(Heading("Files"), Paragraph("Every number above comes from the CSV tables in `data/`; "
                                      "LaTeX tables (booktabs; a document that inputs them needs "
                                      + " and ".join(f"`\\usepackage{{{p}}}`"
                                                     for p in tables.LATEX_PACKAGES)
                                      + ") are in `tables/`, figures (PNG, PDF) in `figures/`."))


def _statistics_blocks(w: _Writer, a: Analysis, caveats: list[str]) -> None:
    """The results table (paired t-tests, as journals print them), the other tests, the notes."""
    w.add(Heading("Statistics"))
    if not len(a.statistics):
        w.add(Paragraph("No tests could be run."))
        return
    st = a.settings
    conf = st.confidence_pct
    res = results_table(a.statistics, a.values)
    workload = "WWL" if st.workload == "wwl" else "raw TLX"
    primary = (f"primary: completion time and {workload}, {st.primary_comparison} vs {st.reference}"
               if st.primary_comparison in a.design["conditions"] else
               f"primary: empty, as the study has no {st.primary_comparison} condition")
    w.add(Paragraph("Paired t-tests, one row per outcome"
                    + (" and comparison" if "Comparison" in res.columns else "")
                    + ". M (SD) are over the participants with both conditions (n = df + 1); "
                    f"differences are condition minus {st.reference}, with their {conf} CI; Holm p "
                    f"is adjusted within the test's family ({primary}; secondary: the other "
                    "t-tests). Every column of every test, with notes, is in "
                    "`data/statistics.csv`."))
    if caveats:
        w.add(Paragraph("**Synthetic participants.** " + " ".join(caveats)))
    w.table(a.statistics, "results", "Results: paired t-tests", csv=False,
            data="data/statistics.csv", shown=res, latex_headers=LATEX_HEADERS)
    other = other_tests_table(a.statistics)
    if len(other):
        w.table(a.statistics, "other_tests",
                "Wilcoxon signed-rank tests (effect size: matched-pairs rank-biserial "
                "r), Shapiro-Wilk tests of the differences"
                + (", and " + mixed_caption(st) if st.mixed else ""),
                csv=False, data="data/statistics.csv", shown=other, latex_headers=LATEX_HEADERS)
    notes = a.statistics[a.statistics["note"].astype(str) != ""]
    seen = list(dict.fromkeys(f"{r.test} on {r.outcome} ({r.comparison}): {r.note}"
                              for r in notes.itertuples()))
    if seen:
        w.add(Paragraph("Notes on individual tests:"), Bullets(seen))


def mixed_caption(settings: AnalysisSettings) -> str:
    """The mixed model's part of the other tests' caption, from the analysis's settings."""
    model = stats.RANDOM_WORDS[settings.mixed_random]
    test = {"containment_t": ("t on the degrees of freedom of the "
                              + ("participant x condition cells"
                                 if settings.mixed_random == "participant_condition"
                                 else "trials")),
            "satterthwaite_t": "t on Satterthwaite's degrees of freedom (the containment df where "
                               "those cannot be computed: the row's df_method)",
            "wald_z": "Wald z"}[settings.mixed_inference]
    return (f"the linear mixed model of completion times ({model}; estimate: the condition's fixed "
            f"effect, s, with its {settings.confidence_pct} CI; {test})")
