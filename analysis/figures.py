"""The report's figures (matplotlib, PNG and PDF), drawn headless.

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas, never through ``pyplot``, so
drawing touches no global state, needs no display and leaves no figure open. Each function takes
tidy data and returns a Figure; :func:`save_figure` writes it as PNG and PDF.

Data shown are the unit of analysis (participant means), except the learning curves, whose points
are the mean over participants of each trial position, and the latency distribution (per frame).
"""
from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from scipy import stats as sps

from . import units
from .schema import PHASES

CONDITION_COLOURS = {"unassisted": "#4c72b0", "assisted": "#dd8452", "assisted_oracle": "#55a868",
                     "placebo": "#8172b3", "wrong_target": "#c44e52"}
PNG_DPI = 150


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _colour(c: str, i: int = 0) -> str:
    return CONDITION_COLOURS.get(c, f"C{i}")


def _ci(x: np.ndarray, confidence: float = 0.95) -> float:
    """Half-width of the t confidence interval of the mean (NaN below 2 values): for paired
    differences, the interval of the paired t-test."""
    x = np.asarray(x, float)
    if x.size < 2:
        return float("nan")
    return float(sps.t.ppf(0.5 + confidence / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def within_ci(wide: np.ndarray, confidence: float = 0.95) -> np.ndarray:
    """Half-widths of within-participant confidence intervals of each condition's mean: the
    participants' values normalised by removing each participant's mean and adding the grand mean
    (Cousineau 2005), the t interval of the normalised values widened by sqrt(J / (J - 1)) for J
    conditions (Morey 2008). For two conditions each half-width is the paired t-test's half-width
    of the difference divided by sqrt(2).

    Parameters
    ----------
    wide : numpy.ndarray
        (n, J) values of the n participants with every one of the J conditions.
    confidence : float

    Returns
    -------
    numpy.ndarray
        (J,) half-widths (NaN with fewer than 2 participants or 2 conditions).
    """
    wide = np.asarray(wide, float)
    n, J = wide.shape if wide.ndim == 2 else (0, 0)
    if n < 2 or J < 2:
        return np.full(max(J, 0), np.nan)
    norm = wide - wide.mean(axis=1, keepdims=True) + wide.mean()
    sd = norm.std(axis=0, ddof=1)
    return sps.t.ppf(0.5 + confidence / 2, n - 1) * sd / np.sqrt(n) * np.sqrt(J / (J - 1))


def measure_range(measure: str) -> tuple[float, float]:
    """The values a measure can take: 0-100 for the NASA-TLX measures, 0-1 for the success rate,
    0 upward for the others (times, lengths, angles, counts)."""
    if measure in units.TLX_MEASURES:
        return 0.0, 100.0
    if measure == "success_rate":
        return 0.0, 1.0
    return 0.0, float("inf")


@dataclass(frozen=True)
class Clip:
    """An interval drawn cut at the bound of its measure's range (marked with an arrow)."""

    what: str
    bound: float

    def text(self) -> str:
        return f"{self.what} (at {self.bound:g})"


@dataclass
class Drawn:
    """A figure with its caption, and the intervals it drew cut at the measure's range."""

    figure: Figure
    caption: str
    clipped: tuple[Clip, ...] = ()


def _clip_note(clipped: list[Clip]) -> str:
    if not clipped:
        return ""
    return (" Intervals that reach beyond the measure's range are cut at its bound and marked with "
            "an arrow: " + "; ".join(c.text() for c in clipped) + ".")


def _interval(ax, x: float, mean: float, half: float, lo: float, hi: float, what: str,
              clipped: list[Clip], **style) -> None:
    """A mean with its interval, cut at [lo, hi] with an arrow where it reaches beyond."""
    if not np.isfinite(half):
        ax.plot([x], [mean], "o", clip_on=False, **style)
        return
    low, high = mean - half, mean + half
    ax.errorbar(x, mean, yerr=[[mean - max(low, lo)], [min(high, hi) - mean]], fmt="o", capsize=4,
                clip_on=False, **style)
    for out, bound, marker in ((low < lo, lo, "v"), (high > hi, hi, "^")):
        if out:
            ax.plot([x], [bound], marker=marker, clip_on=False, **{**style, "ms": 7})
            clipped.append(Clip(what, bound))


def _limit(ax, lo: float, hi: float) -> None:
    """Keep the y axis within [lo, hi] (autoscaled inside it; the whole range when bounded)."""
    if np.isfinite(hi):
        ax.set_ylim(lo, hi)
        return
    bottom, top = ax.get_ylim()
    ax.set_ylim(max(bottom, lo), top)


def _pct(confidence: float) -> str:
    return f"{confidence * 100:g}%"


def paired_figure(values: pd.DataFrame, measure: str | None = None, *,
                  conditions: list[str] | None = None, reference: str = "unassisted",
                  confidence: float = 0.95, ylabel: str | None = None) -> Drawn:
    """The within-participant comparison of one measure, in two panels.

    (a) The headline: each participant's difference (condition - reference; one point per
    participant) per comparison, with the mean difference and its CI, the paired t-test's, and 0
    marked. (b) Each participant's value per condition joined by a line (the seed's Fig. 6), with
    the condition means and within-participant CIs (Cousineau 2005 normalisation with Morey
    2008's correction, :func:`within_ci`) over the participants with every condition. The values'
    axis stays within the measure's range (:func:`measure_range`); an interval cut at a bound is
    marked with an arrow and named in the caption. ``values``: units.VALUE_COLUMNS."""
    v = values if measure is None else values[values["measure"] == measure]
    if not len(v):
        raise ValueError(f"no participant values of {measure or 'any measure'} to draw")
    measure = measure or v["measure"].iloc[0]
    conditions = conditions or units.ordered_conditions(v["condition"])
    wide = v.pivot_table(index="participant", columns="condition", values="value", aggfunc="first")
    wide = wide.reindex(columns=conditions)
    lo, hi = measure_range(measure)
    unit = units.measure_unit(measure)
    label = ylabel or (units.measure_label(measure) + (f" ({unit})" if unit else ""))
    comparisons = [c for c in conditions if c != reference] if reference in conditions else []
    clipped: list[Clip] = []
    fig = _figure(2.2 + 1.1 * max(len(comparisons), 1) + 1.3 * max(len(conditions), 1), 3.8)
    ax_d, ax_v = fig.subplots(1, 2, width_ratios=[max(len(comparisons), 1) + 0.6,
                                                  max(len(conditions), 1)])
    pct = _pct(confidence)
    # (a) differences
    span = hi - lo
    rng = np.random.default_rng(0)  # jitter only; fixed so the figure is reproducible
    for i, c in enumerate(comparisons):
        d = (wide[c] - wide[reference]).dropna().to_numpy(float)
        ax_d.scatter(i + rng.uniform(-0.12, 0.12, d.size), d, s=16, color=_colour(c, i + 1),
                     alpha=0.8, zorder=3, edgecolors="none", clip_on=False)
        if d.size:
            _interval(ax_d, i + 0.3, float(d.mean()), _ci(d, confidence), -span, span,
                      f"the mean difference of {c}", clipped, color="k", ms=5, zorder=4)
    ax_d.axhline(0, color="0.4", lw=0.8, ls="--", zorder=1)
    ax_d.set_xticks(np.arange(len(comparisons)), [f"{c}\n- {reference}" for c in comparisons],
                    fontsize=8)
    ax_d.set_xlim(-0.5, max(len(comparisons), 1) - 0.4)
    ax_d.set_ylabel(f"difference ({unit})" if unit else
                    "difference (points of 0-100)" if measure in units.TLX_MEASURES
                    else "difference")
    ax_d.set_title(f"(a) participants' differences;\nmean, {pct} CI (paired t)", fontsize=9)
    if np.isfinite(span):
        bottom, top = ax_d.get_ylim()
        ax_d.set_ylim(max(bottom, -span), min(top, span))
    # (b) conditions
    x = np.arange(len(conditions), dtype=float)
    segs = []
    for _, row in wide.iterrows():
        pts = [(xi, y) for xi, y in zip(x, row.to_numpy(float)) if np.isfinite(y)]
        if len(pts) > 1:
            segs.append(pts)
    alpha = float(np.clip(8.0 / max(len(wide), 1), 0.08, 0.7))
    ax_v.add_collection(LineCollection(segs, colors="0.5", linewidths=0.8, alpha=alpha))
    complete = wide.dropna()
    half = (within_ci(complete.to_numpy(float), confidence) if len(conditions) > 1
            else np.full(1, np.nan))
    for i, c in enumerate(conditions):
        y = wide[c].dropna().to_numpy(float)
        ax_v.scatter(np.full(y.size, x[i]), y, s=14, color=_colour(c, i), alpha=max(alpha, 0.3),
                     zorder=3, edgecolors="none", clip_on=False)
        if len(complete):
            _interval(ax_v, x[i] + 0.12, float(complete[c].mean()), float(half[i]), lo, hi,
                      f"the within-participant interval of {c}", clipped, color="k", ms=5, zorder=4)
    ax_v.set_xticks(x, conditions, fontsize=8)
    ax_v.set_xlim(-0.5, len(conditions) - 0.5)
    ax_v.set_ylabel(label)
    ax_v.set_title(f"(b) participants (grey);\nmean, within-participant {pct} CI", fontsize=9)
    ax_v.autoscale_view()
    _limit(ax_v, lo, hi)
    name = units.measure_label(measure)
    n = len(complete)
    caption = (f"{name}: (a) each participant's difference, condition minus {reference} (one point "
               f"per participant), with the mean difference and its {pct} CI, the paired t-test's; "
               "(b) each participant's value per condition (lines join a participant's values, "
               f"seed Fig. 6) with the condition means and within-participant {pct} CIs over the "
               f"{n} participants with every condition (Cousineau, 2005, normalisation with "
               "Morey's, 2008, correction), which show the precision of the comparison, not of "
               "each condition's mean.")
    if not comparisons:
        caption = (f"{name}: each participant's value per condition; no {reference} condition to "
                   "compare with, so no differences.")
    return Drawn(fig, caption + _clip_note(clipped), tuple(clipped))


def tlx_figure(values: pd.DataFrame, *, conditions: list[str] | None = None,
               confidence: float = 0.95) -> Drawn:
    """WWL, raw TLX and the six subscales by condition: the mean with its within-participant CI
    (:func:`within_ci`, over the participants with every condition) as a bar, each participant's
    value as a dot. The axis is the scale's 0-100; an interval cut at 0 or 100 is marked with an
    arrow and named in the caption. ``values``: units.VALUE_COLUMNS of the TLX measures."""
    measures = [m for m in units.TLX_MEASURES if m in set(values["measure"])]
    conditions = conditions or units.ordered_conditions(values["condition"])
    fig = _figure(9.0, 3.8)
    ax = fig.add_subplot()
    k = max(len(conditions), 1)
    width = 0.8 / k
    rng = np.random.default_rng(0)  # jitter only; fixed so the figure is reproducible
    clipped: list[Clip] = []
    names = {m: ("WWL" if m == "wwl" else "raw TLX" if m == "raw_tlx" else m) for m in measures}
    for i, m in enumerate(measures):
        v = values[values["measure"] == m]
        wide = v.pivot_table(index="participant", columns="condition", values="value",
                             aggfunc="first").reindex(columns=conditions)
        complete = wide.dropna()
        half = within_ci(complete.to_numpy(float), confidence) if k > 1 else np.full(1, np.nan)
        for j, c in enumerate(conditions):
            y = wide[c].dropna().to_numpy(float)
            xc = i - 0.4 + width * (j + 0.5)
            mean = float(complete[c].mean()) if len(complete) else float("nan")
            ax.bar(xc, mean, width * 0.9, color=_colour(c, j), label=c if i == 0 else None,
                   alpha=0.85)
            xs = xc + rng.uniform(-width / 4, width / 4, y.size)
            ax.scatter(xs, y, s=6, color="k", alpha=0.35 if y.size < 30 else 0.1, zorder=3,
                       edgecolors="none", clip_on=False)
            if np.isfinite(mean):
                _interval(ax, xc, mean, float(half[j]), 0.0, 100.0, f"{names[m]}, {c}", clipped,
                          color="k", ms=2, zorder=4)
    ax.set_xticks(np.arange(len(measures)), [names[m] for m in measures])
    ax.set_ylim(0, 100)
    ax.set_ylabel("NASA-TLX (0-100)")
    ax.legend(frameon=False, fontsize=8, ncols=k, loc="upper right")
    pct = _pct(confidence)
    ax.set_title(f"NASA-TLX by condition: mean, within-participant {pct} CI; dots: participants",
                 fontsize=9)
    caption = ("WWL, raw TLX and subscales by condition" if "wwl" in measures
               else "Raw TLX and subscales by condition")
    caption += (": bars are the means over the participants with every condition, with "
                f"within-participant {pct} CIs (Cousineau, 2005; Morey, 2008); dots are the "
                "participants. The axis is the scale's 0-100." + _clip_note(clipped))
    return Drawn(fig, caption, tuple(clipped))


def learning_positions(trials: pd.DataFrame) -> pd.DataFrame:
    """``trials`` with ``learning_x``: the trial's position in its condition counted from the
    condition's first test trial (1, 2, ...), familiarisation trials at 0 and below.

    Parameters
    ----------
    trials : DataFrame
        The tidy trials table.

    Returns
    -------
    DataFrame
        A copy with ``condition_index`` (:func:`units.add_trial_indices`) and ``learning_x``.
    """
    df = (units.add_trial_indices(trials) if "condition_index" not in trials.columns
          else trials.copy())
    fam = (df["phase"] == PHASES[0]).groupby([df["participant"], df["condition"]]).transform("sum")
    df["learning_x"] = df["condition_index"] - fam.astype(int)
    return df


def learning_curve_figure(trials: pd.DataFrame, measure: str = "completion_time_s", *,
                          confidence: float = 0.95) -> Drawn:
    """Mean (and CI over participants) of successful trials' ``measure`` at each position in
    the condition's sequence of trials: test trials at 1, 2, ..., the condition's familiarisation
    trials (if it had any) at 0 and below, in the shaded band. A protocol that familiarises only
    some conditions (validity: unassisted only) therefore never draws a test trial in the band.
    The axis stays within the measure's range; a band cut at its bound is named in the caption.
    Raises ``ValueError`` when no trial has a value."""
    df = learning_positions(trials)
    ok = df[(df["outcome"] == "success") & df[measure].notna()]
    if not len(ok):
        raise ValueError(f"no successful trial with a value of {measure} to draw")
    lo, hi = measure_range(measure)
    fig = _figure(6.0, 3.6)
    ax = fig.add_subplot()
    fam = df[df["phase"] == PHASES[0]]
    if len(fam):
        ax.axvspan(fam["learning_x"].min() - 0.5, 0.5, color="0.92", zorder=0,
                   label="familiarisation")
    clipped: list[Clip] = []
    for i, c in enumerate(units.ordered_conditions(ok["condition"])):
        d = ok[ok["condition"] == c]
        g = d.groupby("learning_x")[measure]
        idx = np.array(sorted(g.groups))
        m = g.mean().reindex(idx).to_numpy()
        ci = np.nan_to_num(np.array([_ci(g.get_group(k).to_numpy(), confidence) for k in idx]))
        low, high = m - ci, m + ci
        if (low < lo).any():
            clipped.append(Clip(f"the band of {c}", lo))
        if (high > hi).any():
            clipped.append(Clip(f"the band of {c}", hi))
        ax.plot(idx, m, "-o", color=_colour(c, i), label=c, ms=4)
        ax.fill_between(idx, np.maximum(low, lo), np.minimum(high, hi), color=_colour(c, i),
                        alpha=0.2)
    unit = units.measure_unit(measure)
    ax.set_xlabel("trial in condition (test trials 1, 2, ...; familiarisation at 0 and below)"
                  if len(fam) else "test trial in condition")
    ax.set_ylabel(units.measure_label(measure) + (f" ({unit})" if unit else ""))
    ax.legend(frameon=False, fontsize=8)
    pct = _pct(confidence)
    ax.set_title(f"Learning curves: mean and {pct} CI over participants (successful trials)",
                 fontsize=9)
    _limit(ax, lo, hi)
    caption = (f"Learning curves: {units.measure_label(measure).lower()} by trial in each "
               "condition (test trials from 1; the condition's familiarisation trials, shaded, at "
               f"0 and below): the mean over participants with its {pct} CI over participants "
               "(between-participant t) at each position")
    if clipped:
        caption += ("; bands that reach beyond the measure's range are cut at its bound: "
                    + "; ".join(c.text() for c in clipped))
    return Drawn(fig, caption + ".", tuple(clipped))


def _runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """(start, stop, label) of each run of equal labels."""
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    cut = np.flatnonzero(np.diff(labels) != 0) + 1
    starts = np.r_[0, cut]
    stops = np.r_[cut, labels.size]
    return [(int(a), int(b), int(labels[a])) for a, b in zip(starts, stops)]


def segmentation_timeline(truth, predicted, times, segments: list[str], *,
                          title: str | None = None) -> Figure:
    """Ground truth (upper bar) above the predicted segmentation (lower bar) of one sequence, like
    the seed's Fig. 5. ``truth``/``predicted`` are integer segment ids per sample (-1: none),
    ``times`` the sample times in seconds, ``segments`` the names by id."""
    truth, predicted, times = (np.asarray(a) for a in (truth, predicted, times))
    if not (truth.shape == predicted.shape == times.shape):
        raise ValueError(f"truth, predicted and times differ in length: {truth.size}, "
                         f"{predicted.size}, {times.size}")
    dt = float(np.median(np.diff(times))) if times.size > 1 else 1.0
    edges = np.r_[times, times[-1] + dt] if times.size else times
    cmap = [f"C{i % 10}" for i in range(len(segments))]
    fig = _figure(8.0, 2.4)
    ax = fig.add_subplot()
    for y, lab in ((1.0, truth), (0.0, predicted)):
        for a, b, s in _runs(lab):
            colour = cmap[s] if 0 <= s < len(segments) else "white"
            ax.broken_barh([(edges[a], edges[b] - edges[a])], (y + 0.05, 0.85), facecolors=colour,
                           edgecolor="none")
    ax.set_yticks([0.475, 1.475], ["predicted", "ground truth"])
    ax.set_xlim(edges[0] if edges.size else 0, edges[-1] if edges.size else 1)
    ax.set_ylim(0, 2)
    ax.set_xlabel("time (s)")
    used = sorted(set(truth.tolist()) | set(predicted.tolist()))
    from matplotlib.patches import Patch

    handles = [Patch(color=cmap[s], label=segments[s]) for s in used if 0 <= s < len(segments)]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(5, max(len(handles), 1)),
               fontsize=7, frameon=False)
    acc = float(np.mean(truth == predicted)) if truth.size else float("nan")
    ax.set_title(title or f"Segmentation: ground truth above prediction (frame accuracy {acc:.3f})",
                 fontsize=9)
    return fig


def latency_figure(latency: pd.DataFrame) -> Figure:
    """Distribution of the per-frame online time of each module, in milliseconds (box plots on a
    log axis, so sub-millisecond modules and the feature extractor share one axis)."""
    from .tables import latency_long

    long = latency_long(latency)
    mods = list(dict.fromkeys(long["module"]))
    data = [np.maximum(long.loc[long["module"] == m, "time_s"].to_numpy(float) * 1e3, 1e-4)
            for m in mods]
    wide = not ({"module", "time_s"} <= set(latency.columns))
    if wide:
        cols = [c for c in latency.columns
                if pd.api.types.is_numeric_dtype(latency[c]) and c != "frame"]
        mods.append("total")
        data.append(np.maximum(latency[cols].sum(axis=1).to_numpy(float) * 1e3, 1e-4))
    fig = _figure(6.0, 0.6 + 0.45 * len(mods) + 1.0)
    ax = fig.add_subplot()
    ax.boxplot(data, orientation="horizontal", tick_labels=mods, showfliers=True,
               flierprops=dict(ms=2))
    ax.set_xscale("log")
    ax.set_xlabel("time per frame (ms)")
    ax.invert_yaxis()
    ax.set_title("Online segmentation time per frame, by module", fontsize=9)
    return fig


def png_bytes(fig: Figure, dpi: int = PNG_DPI) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save_figure(fig: Figure, stem: str | Path, dpi: int = PNG_DPI) -> tuple[Path, Path, bytes]:
    """Write ``stem.png`` and ``stem.pdf``; returns both paths and the PNG bytes (for embedding)."""
    stem = Path(stem)
    png = png_bytes(fig, dpi)
    # the layout was solved while drawing the PNG; freeze it so the PDF pass does not solve it again
    fig.set_layout_engine("none")
    p_png, p_pdf = stem.with_suffix(".png"), stem.with_suffix(".pdf")
    p_png.write_bytes(png)
    fig.savefig(p_pdf, format="pdf")
    return p_png, p_pdf, png
