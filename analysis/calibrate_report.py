"""The calibration's outputs: tidy CSV tables, the figure and its markdown section.

:func:`write_calibration` writes a :class:`analysis.calibrate.CalibrateResult` into a folder
(``calibrate.csv``, ``power_comparison.csv``, ``calibrate.json``, ``calibrate.png``/``.pdf``,
``calibrate.md``), built in a temporary folder beside it and moved in only when complete; an
existing folder is replaced only with ``overwrite=True``. :func:`section_blocks` builds the
section from those files.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures, tables, units
from .calibrate import (CALIBRATE_COLUMNS, COMPARISON_COLUMNS, FAMILY, UNDECIDED_FACTOR, VERDICTS,
                        CalibrateResult)
from .output_folder import staged_files
from .render import Bullets, Heading, Image, Paragraph, Table, to_markdown_doc

FILES = ("calibrate.csv", "power_comparison.csv", "calibrate.json", "calibrate.png",
         "calibrate.pdf", "calibrate.md")
FIGURE = "calibrate"


#: The mixed model's random structures and inferences in words.
RANDOM_WORDS = {"participant": "random intercept",
                "participant_condition": "+ participant x condition"}
INFERENCE_WORDS = {"wald_z": "Wald z", "containment_t": "t", "satterthwaite_t": "Satterthwaite t"}


def test_label(outcome: str, test: str, random: str, inference: str, correction: str) -> str:
    """A row's test in words: ``paired t, completion time``, ``mixed model (random intercept),
    Wald z``, ..."""
    if test == "mixedlm":
        return (f"mixed model ({RANDOM_WORDS.get(random, random)}), "
                + INFERENCE_WORDS.get(inference, inference))
    if outcome == FAMILY:
        return "paired t, primary family (Holm)"
    label = units.measure_label(outcome).replace("NASA-TLX weighted workload (WWL)", "WWL")
    return f"paired t, {label.lower() if outcome != 'wwl' else label}" + (
        " (Holm)" if correction == "holm" else "")


#: The columns that name one test of the calibration table.
KEY = ["outcome", "test", "random", "inference", "correction"]


def _type_i(t: pd.DataFrame) -> pd.DataFrame:
    """The placebo rows at level alpha (uncorrected tests, the Holm family)."""
    return t[(t["role"] == "type_i") & t["within_nominal"].notna()]


def calibrate_figure(table: pd.DataFrame, comparison: pd.DataFrame):
    """Type-I rate against n for each test (population intervals as bars, the binomial range
    around alpha shaded), and per power contrast the observed power of the primary test (paired
    t on completion time, Holm) with what ``study power`` predicted from the pilots."""
    ti = _type_i(table)
    power = sorted(comparison["contrast"].unique()) if len(comparison) else []
    fig = figures._figure(4.4 * (1 + len(power)), 3.6)
    axes = np.atleast_1d(fig.subplots(1, 1 + len(power)))
    ax = axes[0]
    keys = list(dict.fromkeys(zip(*(ti[k] for k in KEY))))
    width = 0.6 / max(len(keys), 1)
    for i, key in enumerate(keys):
        g = ti[np.logical_and.reduce([ti[k] == v for k, v in zip(KEY, key)])].sort_values("n")
        x = np.arange(len(g)) + (i - (len(keys) - 1) / 2) * width
        ax.errorbar(x, g["rate"], yerr=[g["rate"] - g["ci_low"], g["ci_high"] - g["rate"]],
                    fmt="o", ms=3.5, lw=1, capsize=2, color=f"C{i}", label=test_label(*key))
    if len(ti):
        ns = sorted(ti["n"].unique())
        first = ti.iloc[0]
        ax.axhspan(first["nominal_low"], first["nominal_high"], color="0.85", lw=0,
                   label=f"binomial 95% range at alpha ({int(first['replicates'])} studies)")
        ax.axhline(first["alpha"], color="0.4", lw=0.8, ls="--")
        ax.set_xticks(range(len(ns)), [str(n) for n in ns])
    ax.set_xlabel("participants (n)")
    ax.set_ylabel("rejection rate")
    ax.set_title("type-I error: placebo - unassisted", fontsize=9)
    ax.legend(fontsize=6.5, loc="upper right")
    for ax, contrast in zip(axes[1:], power):
        _power_panel(ax, table, comparison, contrast)
    return fig


def _power_panel(ax, table, comparison, contrast) -> None:
    c = comparison[(comparison["contrast"] == contrast) & (comparison["correction"] == "holm")
                   & (comparison["outcome"] == "completion_time_s")].sort_values("n")
    if len(c):
        ax.plot(c["n"], c["observed"], "-o", ms=3, color="C0", label="population (paired t, Holm)")
        ax.fill_between(c["n"], c["observed_low"], c["observed_high"], color="C0", alpha=0.15, lw=0)
        ax.plot(c["n"], c["predicted"], "--", color="C3", label="study power, first pilot")
        if c["pilots"].max() > 1:
            ax.fill_between(c["n"], c["predicted_p10"], c["predicted_p90"], color="C3", alpha=0.12,
                            lw=0, label=f"study power, pilots' 10-90% ({int(c['pilots'].max())})")
    for k, random in enumerate(RANDOM_WORDS):
        m = table[(table["contrast"] == contrast) & (table["test"] == "mixedlm")
                  & (table["random"] == random)
                  & (table["inference"] == "containment_t")].sort_values("n")
        if len(m):
            ax.plot(m["n"], m["rate"], ":", color=("C2", "C4")[k % 2],
                    label=f"population ({test_label('', 'mixedlm', random, 'containment_t', '')})")
    for level in (0.8, 0.9):
        ax.axhline(level, color="0.6", lw=0.7, ls="--")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("participants (n)")
    ax.set_title(f"power: {contrast} (completion time)", fontsize=9)
    ax.legend(fontsize=6.5, loc="lower right")


def _num(x, d=3) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{d}f}"


#: A verdict of the ``verdict`` column in words.
VERDICT_WORDS = {"holds": "does not exceed alpha",
                 "exceeds": "exceeds alpha",
                 "undecided": "undecided: the population is too small to tell"}


def _type_i_items(t: pd.DataFrame) -> list[str]:
    items = []
    ti = _type_i(t)
    for key, g in ti.groupby(KEY, sort=False):
        g = g.sort_values("n")
        rates = ", ".join(f"{_num(r)} [{_num(lo)}, {_num(hi)}] (n = {n})"
                          for r, lo, hi, n in zip(g["rate"], g["ci_low"], g["ci_high"], g["n"]))
        text = f"{test_label(*key)}: {rates}. "
        by = {v: g.loc[g["verdict"] == v, "n"].tolist() for v in VERDICTS}
        if len(by["holds"]) == len(g):
            text += "The population interval does not exceed alpha at any n."
        else:
            parts = [f"{VERDICT_WORDS[v]} at n = {', '.join(map(str, by[v]))}"
                     for v in VERDICTS if by[v]]
            text += "The population interval: " + "; ".join(parts) + "."
        undecided = g[g["verdict"] == "undecided"]
        if len(undecided):
            text += (" Where it is undecided the population holds "
                     + ", ".join(f"{int(k)} disjoint {'study' if k == 1 else 'studies'} of {n}"
                                 for k, n in zip(undecided["disjoint_studies"], undecided["n"]))
                     + f", too few to tell a rate of alpha from {UNDECIDED_FACTOR:g} x alpha; "
                     "run more participants.")
        decided = g[g["verdict"] != "undecided"]
        if len(decided):   # the binomial range of independent studies: only where it can decide
            outside = decided.loc[~decided["within_nominal"].astype(bool), "n"].tolist()
            inside = decided.loc[decided["within_nominal"].astype(bool), "n"].tolist()
            text += (" Within the binomial range of independent studies at n = "
                     f"{', '.join(map(str, inside))}." if not outside else
                     f" Outside the binomial range of independent studies at n = "
                     f"{', '.join(map(str, outside))}"
                     + (f", within at n = {', '.join(map(str, inside))}." if inside else "."))
        items.append(text)
    return items


def _dependence_text(t: pd.DataFrame) -> str:
    ti = _type_i(t)
    if not len(ti):
        return ""
    g = ti.groupby("n")["effective_replicates"].median()
    pop = int(ti["population"].iloc[0])
    reps = int(ti["replicates"].iloc[0])
    cells = ", ".join(f"{e:.0f} at n = {n}" for n, e in g.items())
    return (f"The {reps} replicate studies per n share the population's {pop} members, so they are "
            f"not independent: the rate estimates the average over the population's possible "
            f"studies, whose precision is set by the population's size. The intervals (`ci_low`, "
            "`ci_high`) come from a delete-one jackknife over members, conservative by "
            "construction, and are never narrower than the Clopper-Pearson interval of the "
            "population's disjoint studies (`disjoint_studies`); they are worth as many "
            f"independent studies as `effective_replicates` (median over the tests: {cells}; never "
            "more than the distinct studies drawn, `distinct_studies`). `verdict` says whether the "
            f"interval exceeds alpha, does not (and rules out {UNDECIDED_FACTOR:g} x alpha), or is "
            "undecided. `binomial_low`/`binomial_high` treat the replicates as independent and are "
            "too narrow; `disjoint_*` analyse one split of the population into studies that share "
            "no member (independent, few).")


def _comparison_items(c: pd.DataFrame) -> list[str]:
    items = []
    c = c[c["correction"] == "holm"]
    for (contrast, outcome), g in c.groupby(["contrast", "outcome"], sort=False):
        g = g.sort_values("n")
        worst = g.loc[g["difference"].abs().idxmax()] if g["difference"].notna().any() else None
        if worst is None:
            continue
        label = units.measure_label(outcome)
        sign = "over" if worst["difference"] < 0 else "under"
        items.append(
            f"{contrast}, {label} (Holm): the first pilot's prediction is furthest from the "
            f"population at n = {int(worst['n'])}: predicted {_num(worst['predicted'], 2)}, "
            f"observed {_num(worst['observed'], 2)} ({abs(worst['difference']) * 100:.0f} points "
            f"{sign}-predicted). The pilot's d_z was {_num(worst['pilot_d_z'], 2)} against the "
            f"population's {_num(worst['population_d_z'], 2)}: study power takes a pilot's "
            "estimate and SD as the truth, so its prediction follows the pilot's sampling error; "
            f"over {int(worst['pilots'])} disjoint pilots the prediction there ranged "
            f"{_num(worst['predicted_p10'], 2)}-{_num(worst['predicted_p90'], 2)} (10-90%), median "
            f"{_num(worst['predicted_median'], 2)}.")
    return items


def _coverage_items(t: pd.DataFrame) -> list[str]:
    items = []
    ct = t[(t["outcome"] == "completion_time_s") & (t["correction"] == "none")]
    for contrast, g in ct.groupby("contrast", sort=False):
        parts = []
        for key, h in g.groupby(["test", "random", "inference"], sort=False):
            h = h.sort_values("n")
            parts.append(f"{test_label('completion_time_s', *key, 'none')} "
                         + ", ".join(f"{_num(v, 2)}" for v in h["coverage"])
                         + f" (n = {', '.join(map(str, h['n']))})")
        items.append(f"{contrast}: coverage of the population's value by the 95% CI: "
                     + "; ".join(parts) + ".")
    return items


def section_blocks(folder: Path, prefix: str = "") -> list:
    """The section's blocks from a folder :func:`write_calibration` wrote; ``prefix`` is the
    folder's path relative to the document that shows them."""
    folder = Path(folder)
    meta = json.loads((folder / "calibrate.json").read_text())
    t = pd.read_csv(folder / "calibrate.csv")
    c = pd.read_csv(folder / "power_comparison.csv")
    t["within_nominal"] = t["within_nominal"].map({True: True, False: False, "True": True,
                                                   "False": False})
    sizes = ", ".join(f"{o} {k}" for o, k in zip(meta["orders"], meta["group_sizes"]))
    lo, hi = (_type_i(t)[["nominal_low", "nominal_high"]].iloc[0].tolist() if len(_type_i(t))
              else (np.nan, np.nan))
    blocks = [
        Heading("Calibration of the primary analysis (simulated population)"),
        Paragraph(
            f"A population of {meta['population']} synthetic participants (condition orders: "
            f"{sizes}) was resampled into {meta['replicates']} studies per n ("
            + ("counterbalanced as the design assigns participants"
               if meta.get("draw", "counterbalanced") == "counterbalanced" else
               "drawn whatever their condition order, as if orders were assigned at random")
            + f", no one twice in a study; seed {meta['seed']}), and each "
            f"study was analysed with the report's primary analysis for every condition against "
            f"unassisted (alpha = {meta['alpha']:g}, two-sided). Placebo cannot act, so its "
            f"rejection rate is the type-I error; the goal is a rate within the binomial 95% range "
            f"around alpha for {meta['replicates']} studies, [{_num(lo)}, {_num(hi)}]."),
        Table(_type_i(t)[KEY + ["n", "rate", "ci_low", "ci_high", "effective_replicates",
                                "verdict", "within_nominal", "disjoint_studies",
                                "disjoint_rate"]].assign(
                  test=lambda d: [test_label(*k) for k in zip(*(d[c] for c in KEY))])
              .drop(columns=["outcome", "random", "inference", "correction"]),
              "Type-I error (placebo - unassisted): rate with the population interval",
              {"rate": 3, "ci_low": 3, "ci_high": 3, "effective_replicates": 0,
               "disjoint_rate": 3, "n": 0, "disjoint_studies": 0}, [f"{prefix}calibrate.csv"]),
        Bullets(_type_i_items(t)),
        Paragraph(_dependence_text(t)),
    ]
    if len(c):
        shown = c[c["correction"] == "holm"][["contrast", "outcome", "n", "observed",
                                              "observed_low", "observed_high", "predicted",
                                              "predicted_median", "predicted_p10", "predicted_p90",
                                              "difference"]]
        blocks += [Table(shown, f"Power (paired t, Holm over the primary family): the population "
                                "against study power's prediction from "
                                f"{meta['pilot_n']}-participant pilots (predicted: the first "
                                f"pilot; median and 10-90%: all {int(c['pilots'].max())} disjoint "
                                "pilots)",
                         {"n": 0}, [f"{prefix}power_comparison.csv"]),
                   Bullets(_comparison_items(c))]
    blocks.append(Bullets(_coverage_items(t)))
    png = folder / f"{FIGURE}.png"
    if png.exists():
        blocks.append(Image(f"{prefix}{FIGURE}.png", "Type-I error and power in studies drawn from "
                            "the population (bars and bands: 95% intervals)", png.read_bytes(),
                            [f"{prefix}{FIGURE}.png", f"{prefix}{FIGURE}.pdf"]))
    check = meta.get("mixed_check") or {}
    notes = []
    if check:
        notes.append(f"The vectorised mixed-model fit was checked against the report's own "
                     f"`analysis.stats.mixed_model` on {check['studies']} drawn studies: largest "
                     f"difference {check['max_abs_diff_estimate']:.2g} in an estimate, "
                     f"{check['max_abs_diff_p']:.2g} in p.")
    if meta.get("left_out"):
        notes.append(f"{len(meta['left_out'])} participant(s) without a complete session were left "
                     f"out: {', '.join(meta['left_out'][:10])}"
                     f"{' ...' if len(meta['left_out']) > 10 else ''}.")
    if notes:
        blocks.append(Bullets(notes))
    blocks.append(Paragraph("Files: " + ", ".join(f"`{prefix}{f}`" for f in FILES)))
    return blocks


def write_calibration(out_dir: Path, result: CalibrateResult, *, overwrite: bool = False,
                      provenance: dict | None = None) -> Path:
    """Write the calibration into ``out_dir`` and return the path of ``calibrate.md``.

    Raises
    ------
    FileExistsError
        ``out_dir`` exists and is not empty, without ``overwrite``.
    """
    with staged_files(out_dir, FILES, overwrite=overwrite) as stage:
        tables.to_csv(result.table[list(CALIBRATE_COLUMNS)], stage / "calibrate.csv")
        tables.to_csv(result.comparison[list(COMPARISON_COLUMNS)], stage / "power_comparison.csv")
        meta = dict(result.summary, provenance=provenance or {}, files=list(FILES))
        (stage / "calibrate.json").write_text(json.dumps(meta, indent=1, default=_json_default))
        figures.save_figure(calibrate_figure(result.table, result.comparison), stage / FIGURE)
        (stage / "calibrate.md").write_text(to_markdown_doc(section_blocks(stage)))
    return Path(out_dir) / "calibrate.md"


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
