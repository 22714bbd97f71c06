"""The power analysis's outputs: tidy CSV tables, the power-curve figure, and its report section.

:func:`write_power` writes a :class:`analysis.power.PowerResult` into a folder (``power.csv``,
``smallest_n.csv``, ``wilcoxon.csv``, ``power.json``, ``power_curve.png``/``.pdf``,
``power.md``), built in a temporary folder beside it and moved in only when complete; an existing
folder is replaced only with ``overwrite=True``. :func:`section_blocks` builds the section from
those files, so ``power.md`` and the report's section (``load_section``) say the same.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures, tables, units
from .power import POWER_COLUMNS, PowerResult
from .output_folder import staged_files
from .render import Bullets, Heading, Image, Paragraph, Table, to_markdown_doc

FILES = ("power.csv", "smallest_n.csv", "wilcoxon.csv", "power.json", "power_curve.png",
         "power_curve.pdf", "power.md")
FIGURE = "power_curve"
_STYLE = {"pilot": "-", "ci_bound": ":", "given": "--"}


def power_figure(table: pd.DataFrame):
    """Power against n: one panel per outcome for the paired t-test (solid: Holm over the
    primary family; faint: uncorrected), one for the mixed model (a colour per trials per
    condition), a line style per effect source, 95% intervals as bands, 80% and 90% marked."""
    paired = table[table["model"] == "paired_t"]
    mixed = table[table["model"] == "mixedlm"]
    panels = ([("paired_t", m) for m in paired["outcome"].unique()]
              + ([("mixedlm", None)] if len(mixed) else []))
    fig = figures._figure(4.2 * len(panels), 3.4)
    axes = np.atleast_1d(fig.subplots(1, len(panels), sharey=True))
    for ax, (model, outcome) in zip(axes, panels):
        if model == "paired_t":
            _paired_panel(ax, paired[paired["outcome"] == outcome], outcome)
        else:
            _mixed_panel(ax, mixed)
        for level in (0.8, 0.9):
            ax.axhline(level, color="0.6", lw=0.7, ls="--")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("participants (n)")
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("power")
    return fig


def _band(ax, g, colour, style, label, alpha=1.0):
    g = g.sort_values("n")
    ax.plot(g["n"], g["power"], ls=style, color=colour, label=label, alpha=alpha)
    ax.fill_between(g["n"], g["power_ci_low"], g["power_ci_high"], color=colour, alpha=0.15 * alpha,
                    lw=0)


def _paired_panel(ax, t: pd.DataFrame, outcome: str) -> None:
    for i, (source, g) in enumerate(t.groupby("effect_source", sort=False)):
        eff = g["effect"].iloc[0]
        _band(ax, g[g["correction"] == "holm"], f"C{i}", _STYLE.get(source, "-"),
              f"{source} ({eff:.3g}), Holm")
        _band(ax, g[g["correction"] == "none"], f"C{i}", _STYLE.get(source, "-"), None, alpha=0.35)
    ax.set_title(f"paired t: {units.measure_label(outcome)}", fontsize=9)


def _mixed_panel(ax, t: pd.DataFrame) -> None:
    for i, (k, gk) in enumerate(t.groupby("trials_per_condition")):
        for source, g in gk.groupby("effect_source", sort=False):
            _band(ax, g, f"C{i + 3}", _STYLE.get(source, "-"),
                  f"{k} trials, {source} ({g['effect'].iloc[0]:.3g})")
    ax.set_title("mixed model: completion time", fontsize=9)


def _num(x, d=2) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{d}f}"


def _pilot_items(pilot: dict) -> list[str]:
    items = []
    for m, p in pilot["paired"].items():
        unit = units.measure_unit(m)
        u = f" {unit}" if unit else ""
        items.append(f"{units.measure_label(m)}: n = {p['n']} pairs, mean difference "
                     f"{_num(p['estimate'])}{u} (95% CI [{_num(p['ci_low'])}, "
                     f"{_num(p['ci_high'])}]), SD {_num(p['sd'])}{u}, d_z = {_num(p['d_z'])}; "
                     f"unassisted mean {_num(p['reference_mean'])}{u}; CI bound nearer zero "
                     f"{_num(p['ci_bound'])}{u}" + (" (the CI crosses zero: power there is alpha)"
                                                    if p["ci_bound"] == 0 else "") + ".")
    if len(pilot["paired"]) > 1:
        items.append(f"Correlation of the participants' differences between the outcomes: r = "
                     f"{_num(pilot['correlation'])} ({pilot['correlation_note']}).")
    mx = pilot.get("mixed")
    if mx:
        items.append(f"Mixed model (completion time): b = {_num(mx['estimate'])} s (95% CI "
                     f"[{_num(mx['ci_low'])}, {_num(mx['ci_high'])}]), random-intercept SD "
                     f"{_num(np.sqrt(mx['tau2']))} s, "
                     + (f"participant x condition SD {_num(np.sqrt(mx['omega2']))} s, "
                        if mx.get("random") == "participant_condition" else "")
                     + f"residual SD {_num(np.sqrt(mx['sigma2']))} s, practice "
                     f"{_num(mx['session'], 3)} s per trial, {mx['n_fam']} familiarisation trials "
                     f"before the test trials; {mx['participants']} participants.")
        c = mx.get("check")
        if c:
            items.append(f"The vectorised mixed-model fit was checked against the report's own "
                         f"`analysis.stats.mixed_model` on {c['replicates']} simulated studies: "
                         f"largest difference {c['max_abs_diff_estimate']:.2g} in the estimate, "
                         f"{c['max_abs_diff_p']:.2g} in p.")
    if pilot.get("given_effects"):
        items.append("Given smallest effect of interest (effect=" + str(pilot["effect"]) + "): "
                     + ", ".join(f"{m} {v:.4g}" for m, v in pilot["given_effects"].items())
                     + ".")
    return items


def _wilcoxon_text(w: pd.DataFrame, alpha: float, csv: str) -> str:
    cannot = w.loc[~w["can_reach_alpha"], "n"].tolist()
    if not cannot:
        return (f"Exact Wilcoxon signed-rank test: at every n of the grid the smallest two-sided p "
                f"(2 / 2^n) is below {alpha:g}.")
    return (f"Exact Wilcoxon signed-rank test: at n = {', '.join(map(str, cannot))} its smallest "
            f"two-sided p (2 / 2^n; {w['min_p'].iloc[0]:.4g} at n = {w['n'].iloc[0]}) is not below "
            f"{alpha:g}, so it cannot reject at all there, whatever the effect (`{csv}` lists "
            "every n).")


def section_blocks(folder: Path, prefix: str = "") -> list:
    """The power section's blocks from a folder :func:`write_power` wrote; ``prefix`` is the
    folder's path relative to the document that shows them (``power/`` in the report)."""
    folder = Path(folder)
    pilot = json.loads((folder / "power.json").read_text())
    smallest = pd.read_csv(folder / "smallest_n.csv")
    wil = pd.read_csv(folder / "wilcoxon.csv")
    files = [f"{prefix}{f}" for f in FILES]
    alpha = pilot["alpha"]
    blocks = [Heading("Sample size (simulated from this study as a pilot)"),
              Paragraph("New studies were simulated from the models the report fits to this study "
                        f"and analysed with the report's own primary tests (alpha = {alpha:g}, "
                        f"two-sided; seed {pilot['seed']}). Power is the share of simulated "
                        "studies with p < alpha (Holm: the Holm-adjusted p over the primary "
                        "family), with a 95% Wilson interval."),
              Bullets(_pilot_items(pilot)),
              Table(smallest, "Smallest n of the grid whose simulated power reaches 80% and 90% "
                    "(empty: not reached up to max_n)",
                    {"effect": 3, "power_at_max_n": 3, "n_for_80": 0, "n_for_90": 0},
                    [f"{prefix}smallest_n.csv"]),
              Paragraph(_wilcoxon_text(wil, alpha, f"{prefix}wilcoxon.csv"))]
    png = folder / f"{FIGURE}.png"
    if png.exists():
        blocks.append(Image(f"{prefix}{FIGURE}.png", "Simulated power against the number of "
                            "participants (bands: 95% intervals; dashed lines: "
                            "80% and 90%)", png.read_bytes(),
                            [f"{prefix}{FIGURE}.png", f"{prefix}{FIGURE}.pdf"]))
    blocks.append(Bullets(pilot.get("notes", [])))
    blocks.append(Paragraph("Files: " + ", ".join(f"`{f}`" for f in files)))
    return blocks


def load_section(folder: Path, prefix: str = "power/") -> list | None:
    """The section's blocks when ``folder`` holds a power analysis, else None."""
    folder = Path(folder)
    return section_blocks(folder, prefix) if (folder / "power.json").is_file() else None


def write_power(out_dir: Path, result: PowerResult, *, overwrite: bool = False,
                provenance: dict | None = None) -> Path:
    """Write the power analysis into ``out_dir`` and return the path of ``power.md``.

    Raises
    ------
    FileExistsError
        ``out_dir`` exists and is not empty, without ``overwrite``.
    """
    with staged_files(out_dir, FILES, overwrite=overwrite) as stage:
        tables.to_csv(result.table[list(POWER_COLUMNS)], stage / "power.csv")
        tables.to_csv(result.smallest, stage / "smallest_n.csv")
        tables.to_csv(result.wilcoxon, stage / "wilcoxon.csv")
        meta = dict(result.pilot, notes=result.notes, provenance=provenance or {},
                    files=list(FILES))
        (stage / "power.json").write_text(json.dumps(meta, indent=1, default=_json_default))
        figures.save_figure(power_figure(result.table), stage / FIGURE)
        (stage / "power.md").write_text(to_markdown_doc(section_blocks(stage)))
    return Path(out_dir) / "power.md"


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
