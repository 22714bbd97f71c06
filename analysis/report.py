"""``write_report``: a study's tidy tables in, a complete report folder out.

The folder holds ``report.md``, a self-contained ``report.html`` (figures embedded), ``figures/``
(PNG and PDF), ``tables/`` (booktabs LaTeX), ``data/`` (the tidy CSV tables every number came
from) and ``manifest.json`` (the files written, so a later ``overwrite=True`` removes exactly
those). The report opens with its provenance and with what was excluded and why; missing data
(a participant without TLX, an aborted trial, a single condition) is reported, never fatal.

An existing, non-empty report folder is never overwritten silently: without ``overwrite=True``
:func:`write_report` raises ``FileExistsError`` naming the path. The new report is built in a
temporary folder beside the target and moved in only when complete, so a failure leaves the old
report as it was.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np
import pandas as pd

from . import figures, stats, tables, units
from .compare import Analysis, analyse
from .render import Bullets, Heading, Image, Paragraph, Table, to_html_doc, to_markdown_doc
from .schema import PRIMARY_COMPARISON, REFERENCE, TLX_SCALES, validate_tlx, validate_trials

MANIFEST = "manifest.json"
#: ``study power``'s folder inside a report folder: not the report's, never replaced by it.
POWER_DIR = "power"
MANIFEST_SCHEMA = "assistance-study/report"
MANIFEST_VERSION = 1
#: Above this many participants, per-participant tables show only their "All" row in the report
#: text (the full tables are in data/ and tables/).
MAX_ROWS_INLINE = 40
#: Provenance items shown first, in this order; other keys of ``provenance`` follow.
PROVENANCE_KEYS = ("study", "protocol", "code_version", "segmenter_model")

_STAT_SHOW = ["outcome", "comparison", "family", "test", "n", "mean_unassisted", "mean_assisted", "mean_diff",
              "ci_low", "ci_high", "statistic", "df", "p", "p_holm", "effect_size", "effect_name"]
_STAT_DIGITS = {"p": 4, "p_holm": 4, "statistic": 3, "effect_size": 3, "df": 0}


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
        rows.append(dict(participant=d.participant, condition=d.condition or "", block=d.block if d.block is not None else "",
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
            (root / sub).mkdir(parents=True, exist_ok=True)

    def csv(self, df: pd.DataFrame, name: str) -> str:
        rel = f"data/{name}.csv"
        if rel in self.files:
            raise RuntimeError(f"report bug: {rel} written twice")
        tables.to_csv(df, self.root / rel)
        self.files.append(rel)
        return rel

    def table(self, df: pd.DataFrame, name: str, caption: str, digits=2, inline: pd.DataFrame | None = None,
              latex: bool = True, csv: bool = True) -> None:
        """A table in the text, its CSV in data/ (``csv=False``: already written under ``name``)
        and its LaTeX in tables/."""
        files = [self.csv(df, name) if csv else f"data/{name}.csv"]
        if latex:
            rel = f"tables/{name}.tex"
            (self.root / rel).write_text(tables.to_latex(df, caption=caption, label=f"tab:{name}", digits=digits))
            self.files.append(rel)
            files.append(rel)
        self.blocks.append(Table(df if inline is None else inline, caption, digits, files))

    def figure(self, fig, name: str, caption: str) -> None:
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
        items.append(f"{d['familiarisation_excluded']} familiarisation trials: excluded by design (the analysis uses "
                     f"{d['phase']} trials only).")
    items.append(f"Unit of analysis: each participant's mean per condition; {d['trials_used']} successful "
                 f"{d['phase'] or ''} trials feed completion time.")
    excl = a.exclusions
    if len(excl):
        counts = excl.assign(kind=excl["reason"].astype(str).str.split(";").str[0].str.replace(r"\(.*\)", "", regex=True)
                             .str.strip()).groupby("kind").agg(rows=("reason", "size"),
                                                              participants=("participant", "nunique"))
        for kind, r in counts.iterrows():
            items.append(f"{kind}: {r['rows']} row(s), {r['participants']} participant(s).")
    else:
        items.append("Nothing else was excluded.")
    w.add(Bullets(items))
    if len(excl):
        show = excl if len(excl) <= MAX_ROWS_INLINE else excl.head(MAX_ROWS_INLINE)
        cap = "Exclusions" + ("" if len(excl) <= MAX_ROWS_INLINE else
                              f" (first {MAX_ROWS_INLINE} of {len(excl)} rows; all in data/exclusions.csv)")
        w.table(excl, "exclusions", cap, inline=show, latex=False)
    else:
        w.csv(excl, "exclusions")


def _participant_table(w: _Writer, df: pd.DataFrame, name: str, caption: str) -> None:
    n_all = df.attrs.get("n_all", 0)
    cap = f"{caption}; All = mean of the {n_all} participant means with every condition"
    inline = df if len(df) - 1 <= MAX_ROWS_INLINE else df[df["participant"] == tables.ALL]
    if inline is not df:
        cap += f" ({len(df) - 1} participants: All row shown, every row in data/{name}.csv)"
    w.table(df, name, cap, inline=inline)


def _stat_rows(a: Analysis, **where) -> pd.DataFrame:
    s = a.statistics
    for k, v in where.items():
        s = s[s[k].isin(v if isinstance(v, (list, tuple, set)) else [v])]
    return s


def _results_blocks(w: _Writer, a: Analysis) -> None:
    w.add(Heading("Results in brief"))
    if not a.design["comparisons"]:
        held = (f"hold only the condition(s) {', '.join(a.design['conditions'])}" if a.design["conditions"]
                else "are none")
        w.add(Paragraph(f"No paired comparison is possible: the {a.design['phase'] or ''} trials {held}. "
                        "Tables show what there is."))
        return
    items = []
    prim = _stat_rows(a, family="primary")
    for r in prim.itertuples(index=False):
        items.append(stats.apa(r._asdict()))
    for r in _stat_rows(a, test="mixedlm").itertuples(index=False):
        items.append(stats.apa(r._asdict()))
    for r in _stat_rows(a, test="wilcoxon", outcome=["completion_time_s", "wwl"],
                        comparison=f"{PRIMARY_COMPARISON} - {REFERENCE}").itertuples(index=False):
        items.append(stats.apa(r._asdict()))
    n = a.design["n_primary"]
    if n >= 2:
        dz = stats.sensitivity_power(n)
        items.append(f"Sensitivity: with n = {n} pairs, a two-sided paired t-test at alpha = .05 has 80% power only "
                     f"for |d_z| >= {dz:.2f}.")
    w.add(Paragraph("Primary family (Holm-corrected): paired t-tests on completion time and WWL, "
                    f"{PRIMARY_COMPARISON} minus {REFERENCE}; negative differences mean lower with assistance."),
          Bullets(items or ["No primary test could be computed (see the exclusions)."]))


def _segmentation_blocks(w: _Writer, seg: Mapping) -> None:
    w.add(Heading("Segmentation"))
    if seg.get("model"):
        w.add(Paragraph(f"Segmenter model: `{seg['model']}`."))
    if seg.get("accuracy") is not None and len(seg["accuracy"]):
        acc = seg["accuracy"]
        w.csv(acc, "segmentation_per_sequence")
        by = [c for c in ("method", "decoding", "split") if c in acc.columns] or ["split"]
        w.table(tables.accuracy_table(acc, by=by), "segmentation_accuracy",
                "Segmentation of held-out and training demonstrations (seed Table I): mean and SD over "
                f"sequences per {' x '.join(by)} (accuracy 0-1; edit and F1 0-100)", digits=3)
    if seg.get("closed_loop") is not None and len(seg["closed_loop"]):
        cl = seg["closed_loop"]
        w.csv(cl, "closed_loop_per_trial")
        num = [c for c in cl.columns if pd.api.types.is_numeric_dtype(cl[c]) and c not in ("trial", "block", "attempt")]
        summ = pd.DataFrame([dict(metric=c, n=int(cl[c].notna().sum()), mean=float(cl[c].mean()),
                                  sd=float(cl[c].std(ddof=1))) for c in num])
        w.table(summ, "closed_loop", "Closed loop, over the study's assisted trials (times in s, accuracy 0-1)", digits=3)
    left = seg.get("closed_loop_left_out")
    if left is not None and len(left):
        w.csv(left, "closed_loop_left_out")
        w.table(left, "closed_loop_left_out", "Trial files left out of the closed-loop measures, "
                "and why (they failed the check against the SHA-256 their rows recorded)")
    if seg.get("latency") is not None and len(seg["latency"]):
        lat = seg["latency"]
        w.csv(tables.latency_long(lat), "latency_per_frame")
        w.table(tables.latency_table(lat), "latency", "Online time per frame by module (ms; seed Table II), "
                "streaming held-out demonstrations", digits=2)
        w.figure(figures.latency_figure(lat), "latency", "Online segmentation time per frame, by module")
    live = seg.get("live_latency")
    if live is not None and len(live):
        live = live.drop(columns=[c for c in ("trial_id",) if c in live.columns])
        w.csv(tables.latency_long(live), "live_latency_per_frame")
        w.table(tables.latency_table(live), "live_latency", "Online time per frame by module (ms), in the "
                "study's own assisted trials (the segmenter ran beside the simulation)", digits=2)
    tl = seg.get("timeline")
    if tl is not None:
        w.figure(figures.segmentation_timeline(tl["truth"], tl["predicted"], tl["times"], list(tl["segments"]),
                                               title=tl.get("title")),
                 "segmentation_timeline", tl.get("title") or "A demonstration: ground truth above prediction")


def write_report(out_dir: str | Path, trials: pd.DataFrame, tlx: pd.DataFrame | None,
                 provenance: Mapping, segmentation: Mapping | None = None,
                 exclusions: pd.DataFrame | Iterable[Mapping] | None = None, *, overwrite: bool = False,
                 phase: str | None = "test", mixed: bool = True, power_section: list | None = None) -> Path:
    """Write the report of a study into ``out_dir`` and return the path of ``report.md``.

    ``trials``/``tlx``: tidy tables (schema.TRIAL_COLUMNS / TLX_COLUMNS; validated here, a bad row
    raises ``SchemaError``); ``tlx`` may be None or empty. ``provenance``: at least ``protocol``,
    ``code_version``, ``segmenter_model`` (shown as "not recorded" when absent); other keys are
    listed too. ``segmentation`` (optional): ``model`` (str), ``accuracy`` (DataFrame, one row per
    sequence: ``split`` + metric columns), ``latency`` (per-frame module times in s, wide or
    ``module``/``time_s``), ``closed_loop`` (per assisted trial, e.g. ``accuracy``,
    ``activation_delay_s``), ``timeline`` (dict of ``truth``, ``predicted``, ``times``, ``segments``
    [, ``title``]). ``exclusions``: declared exclusions (``participant``, ``reason`` [, ``condition``,
    ``block``, ``trial``]) removed before analysis and listed. ``overwrite``: replace the files of an
    existing report; without it a non-empty ``out_dir`` raises ``FileExistsError`` (its ``power/``
    folder, ``study power``'s, does not count and is kept). ``power_section``: blocks of that
    analysis (``analysis.power_report.load_section``), shown after the sensitivity power.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise FileExistsError(f"{out_dir} exists and is not a folder")
    if out_dir.is_dir() and any(p.name != POWER_DIR for p in out_dir.iterdir()) and not overwrite:
        first = out_dir / "report.md" if (out_dir / "report.md").exists() else out_dir
        raise FileExistsError(f"{first} already exists; pass overwrite=True to replace the report in {out_dir}")
    trials = validate_trials(trials)
    tlx = validate_tlx(tlx) if tlx is not None and len(tlx) else None
    declared = _declared(exclusions)
    people = _people(trials)
    trials, tlx, declared_rows = _apply_declared(trials, tlx, declared)
    a = analyse(trials, tlx, phase=phase, mixed=mixed)
    if len(declared_rows):
        a.exclusions = pd.concat([declared_rows, a.exclusions], ignore_index=True)

    out_dir.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        w = _Writer(stage)
        _build(w, a, trials, tlx, provenance, segmentation, declared_rows, people, power_section)
        study = str(provenance.get("study") or (trials["study"].iloc[0] if len(trials) else "study"))
        (stage / "report.md").write_text(to_markdown_doc(w.blocks))
        (stage / "report.html").write_text(to_html_doc(w.blocks, f"Study report: {study}"))
        w.files += ["report.md", "report.html"]
        manifest = dict(schema=MANIFEST_SCHEMA, version=MANIFEST_VERSION, files=sorted(w.files + [MANIFEST]),
                        provenance={k: str(v) for k, v in provenance.items()})
        (stage / MANIFEST).write_text(json.dumps(manifest, indent=1))
        _install(stage, out_dir, manifest["files"])
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return out_dir / "report.md"


def _install(stage: Path, out_dir: Path, files: list[str]) -> None:
    """Replace the previous report's files (those its manifest lists) with the staged ones."""
    out_dir.mkdir(parents=True, exist_ok=True)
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
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / f, dest)


def _build(w: _Writer, a: Analysis, trials, tlx, provenance: Mapping, segmentation, declared_rows, people: str,
           power_section: list | None = None) -> None:
    d = a.design
    study = provenance.get("study") or (trials["study"].iloc[0] if len(trials) else "")
    w.add(Heading(f"Study report: {study}", 1), Heading("Provenance"))
    prov = {k: provenance.get(k) for k in PROVENANCE_KEYS}
    prov["study"] = study
    prov.update({k: v for k, v in provenance.items() if k not in PROVENANCE_KEYS})
    prov["participants"] = people + (f"; {trials['participant'].nunique()} after declared exclusions"
                                     if len(declared_rows) else "")
    prov["conditions"] = ", ".join(d["conditions"]) or "none"
    prov["condition orders"] = "; ".join(f"{k}: {v}" for k, v in d["orders"].items()) or "none"
    prov["trials"] = f"{d['trials_total']} ({', '.join(f'{k} {v}' for k, v in d['outcomes'].items())} in the analysed phase)"
    prov["NASA-TLX forms"] = str(d["tlx_forms"])
    prov_df = pd.DataFrame({"item": list(prov), "value": [("not recorded" if v in (None, "") else str(v))
                                                        for v in prov.values()]})
    w.table(prov_df, "provenance", "Provenance", latex=False)
    _exclusion_blocks(w, a, declared_rows)
    _results_blocks(w, a)

    # tidy sources
    w.csv(trials, "trials")
    if tlx is not None:
        w.csv(tlx, "tlx")
    w.csv(a.values, "participant_values")
    w.csv(a.statistics, "statistics")
    w.csv(a.power, "power")

    w.add(Heading("Completion time"))
    ct = tables.condition_table(a.values, measure="completion_time_s")
    _participant_table(w, ct, "completion_time", "Completion time (s), mean of successful test trials per "
                                                 "participant (seed Table III)")
    w.figure(figures.paired_figure(a.values, "completion_time_s"), "completion_time",
             "Completion time by condition; lines join each participant's means (seed Fig. 6)")
    w.figure(figures.learning_curve_figure(trials), "learning_curves", "Learning curves over trials by condition")

    w.add(Heading("Success rate"))
    w.table(tables.success_table(trials, d["phase"]), "success_rate",
            "Trials by outcome per condition; success_rate = successes / (successes + failures), 0-1; "
            "aborted trials are left out of the rate", digits=3)

    w.add(Heading("Workload (NASA-TLX)"))
    if tlx is None or not any(m in set(a.values["measure"]) for m in units.TLX_MEASURES):
        w.add(Paragraph("No NASA-TLX forms: no workload tables or tests."))
    else:
        wwl = tables.condition_table(a.values, measure="wwl")
        _participant_table(w, wwl, "wwl", "NASA-TLX weighted workload per participant (seed Table IV)")
        w.table(tables.tlx_summary_table(tlx), "tlx_summary", "NASA-TLX per condition: mean and SD over participants")
        for m in ["raw_tlx", *TLX_SCALES]:
            _participant_table(w, tables.condition_table(a.values, measure=m), f"tlx_{m}" if m != "raw_tlx" else m,
                               f"{units.measure_label(m)} per participant")
        w.figure(figures.paired_figure(a.values, "wwl"), "wwl", "WWL by condition; lines join each participant")
        w.figure(figures.tlx_figure(a.values[a.values["measure"].isin(list(units.TLX_MEASURES))]), "tlx",
                 "WWL, raw TLX and subscales by condition")

    sec = tables.secondary_table(trials, d["phase"])
    w.add(Heading("Secondary outcomes"))
    if len(sec):
        w.table(sec, "secondary", "Secondary outcomes per condition: mean and SD of participant means", digits=3)
    else:
        w.add(Paragraph("The trials table has no secondary outcome columns (drops, regrasps, "
                        "grasp_orientation_error_rad, path_length_m)."))

    w.add(Heading("Statistics"))
    w.add(Paragraph("One row per test (data/statistics.csv has every column, including notes). Differences are "
                    "condition minus unassisted. Families for Holm: primary (t on completion time and WWL, "
                    "assisted), secondary (other t-tests), nonparametric (Wilcoxon), assumption (Shapiro-Wilk), "
                    "sensitivity (mixed model)."))
    if len(a.statistics):
        w.table(a.statistics[_STAT_SHOW], "statistics", "All tests", digits=_STAT_DIGITS, csv=False)
        notes = a.statistics[a.statistics["note"].astype(str) != ""]
        seen = list(dict.fromkeys(f"{r.test} on {r.outcome} ({r.comparison}): {r.note}" for r in notes.itertuples()))
        if seen:
            w.add(Paragraph("Notes on individual tests:"), Bullets(seen))
    else:
        w.add(Paragraph("No tests could be run."))
    w.add(Heading("Sensitivity power"))
    w.table(a.power, "power", csv=False, caption="Smallest d_z detectable with the stated power (two-sided paired t-test)", digits=3)
    if power_section:
        w.add(*power_section)

    if segmentation:
        _segmentation_blocks(w, segmentation)
    w.add(Heading("Files"), Paragraph("Every number above comes from the CSV tables in `data/`; LaTeX tables "
                                      "(booktabs) are in `tables/`, figures (PNG, PDF) in `figures/`."))
