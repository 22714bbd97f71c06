"""The report's figures (matplotlib, PNG and PDF), drawn headless.

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas, never through ``pyplot``, so
drawing touches no global state, needs no display and leaves no figure open. Each function takes
tidy data and returns a Figure; :func:`save_figure` writes it as PNG and PDF.

Data shown are the unit of analysis (participant means), except the learning curves, whose points
are the mean over participants of each trial position, and the latency distribution (per frame).
"""
from __future__ import annotations

import io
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
    """Half-width of the t confidence interval of the mean (NaN below 2 values)."""
    x = np.asarray(x, float)
    if x.size < 2:
        return float("nan")
    return float(sps.t.ppf(0.5 + confidence / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def paired_figure(values: pd.DataFrame, measure: str | None = None, *, conditions: list[str] | None = None,
                  ylabel: str | None = None, title: str | None = None) -> Figure:
    """Each participant's value per condition joined by a line (the seed's Fig. 6), with the
    condition means and 95% CIs over participants in black. ``values``: units.VALUE_COLUMNS."""
    v = values if measure is None else values[values["measure"] == measure]
    if not len(v):
        raise ValueError(f"no participant values of {measure or 'any measure'} to draw")
    measure = measure or v["measure"].iloc[0]
    conditions = conditions or units.ordered_conditions(v["condition"])
    wide = v.pivot_table(index="participant", columns="condition", values="value", aggfunc="first")
    wide = wide.reindex(columns=conditions)
    fig = _figure(1.6 + 1.3 * max(len(conditions), 1), 3.6)
    ax = fig.add_subplot()
    x = np.arange(len(conditions), dtype=float)
    segs = []
    for _, row in wide.iterrows():
        pts = [(xi, y) for xi, y in zip(x, row.to_numpy(float)) if np.isfinite(y)]
        if len(pts) > 1:
            segs.append(pts)
    alpha = float(np.clip(8.0 / max(len(wide), 1), 0.08, 0.7))
    ax.add_collection(LineCollection(segs, colors="0.5", linewidths=0.8, alpha=alpha))
    for i, c in enumerate(conditions):
        y = wide[c].dropna().to_numpy(float)
        ax.scatter(np.full(y.size, x[i]), y, s=14, color=_colour(c, i), alpha=max(alpha, 0.3), zorder=3,
                   edgecolors="none")
        if y.size:
            ax.errorbar(x[i] + 0.12, y.mean(), yerr=_ci(y) if y.size > 1 else None, fmt="o", color="k",
                        capsize=4, zorder=4, ms=5)
    ax.set_xticks(x, conditions)
    ax.set_xlim(-0.5, len(conditions) - 0.5)
    unit = units.measure_unit(measure)
    ax.set_ylabel(ylabel or (units.measure_label(measure) + (f" ({unit})" if unit else "")))
    ax.set_title(title or f"{units.measure_label(measure)}\nparticipants (grey); mean, 95% CI (black)",
                 fontsize=9)
    ax.autoscale_view()
    return fig


def tlx_figure(values: pd.DataFrame, *, conditions: list[str] | None = None) -> Figure:
    """WWL, raw TLX and the six subscales by condition: mean and 95% CI over participants, with
    each participant's value as a dot. ``values``: units.VALUE_COLUMNS of the TLX measures."""
    measures = [m for m in units.TLX_MEASURES if m in set(values["measure"])]
    conditions = conditions or units.ordered_conditions(values["condition"])
    fig = _figure(9.0, 3.6)
    ax = fig.add_subplot()
    k = max(len(conditions), 1)
    width = 0.8 / k
    rng = np.random.default_rng(0)  # jitter only; fixed so the figure is reproducible
    for j, c in enumerate(conditions):
        means, cis = [], []
        for i, m in enumerate(measures):
            y = values.loc[(values["measure"] == m) & (values["condition"] == c), "value"].to_numpy(float)
            means.append(y.mean() if y.size else np.nan)
            cis.append(_ci(y))
            xs = i - 0.4 + width * (j + 0.5) + rng.uniform(-width / 4, width / 4, y.size)
            ax.scatter(xs, y, s=6, color="k", alpha=0.35 if y.size < 30 else 0.1, zorder=3, edgecolors="none")
        ax.bar(np.arange(len(measures)) - 0.4 + width * (j + 0.5), means, width * 0.9, yerr=cis,
               color=_colour(c, j), label=c, capsize=3, alpha=0.85)
    ax.set_xticks(np.arange(len(measures)), [("WWL" if m == "wwl" else "raw TLX" if m == "raw_tlx" else m)
                                             for m in measures])
    ax.set_ylim(0, 100)
    ax.set_ylabel("NASA-TLX (0-100)")
    ax.legend(frameon=False, fontsize=8, ncols=k)
    ax.set_title("NASA-TLX by condition: mean and 95% CI over participants; dots: participants", fontsize=9)
    return fig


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
    df = units.add_trial_indices(trials) if "condition_index" not in trials.columns else trials.copy()
    fam = (df["phase"] == PHASES[0]).groupby([df["participant"], df["condition"]]).transform("sum")
    df["learning_x"] = df["condition_index"] - fam.astype(int)
    return df


def learning_curve_figure(trials: pd.DataFrame, measure: str = "completion_time_s") -> Figure:
    """Mean (and 95% CI over participants) of successful trials' ``measure`` at each position in
    the condition's sequence of trials: test trials at 1, 2, ..., the condition's familiarisation
    trials (if it had any) at 0 and below, in the shaded band. A protocol that familiarises only
    some conditions (validity: unassisted only) therefore never draws a test trial in the band.
    Raises ``ValueError`` when no trial has a value."""
    df = learning_positions(trials)
    ok = df[(df["outcome"] == "success") & df[measure].notna()]
    if not len(ok):
        raise ValueError(f"no successful trial with a value of {measure} to draw")
    fig = _figure(6.0, 3.6)
    ax = fig.add_subplot()
    fam = df[df["phase"] == PHASES[0]]
    if len(fam):
        ax.axvspan(fam["learning_x"].min() - 0.5, 0.5, color="0.92", zorder=0, label="familiarisation")
    for i, c in enumerate(units.ordered_conditions(ok["condition"])):
        d = ok[ok["condition"] == c]
        g = d.groupby("learning_x")[measure]
        idx = np.array(sorted(g.groups))
        m = g.mean().reindex(idx).to_numpy()
        ci = np.array([_ci(g.get_group(k).to_numpy()) for k in idx])
        ax.plot(idx, m, "-o", color=_colour(c, i), label=c, ms=4)
        ax.fill_between(idx, m - np.nan_to_num(ci), m + np.nan_to_num(ci), color=_colour(c, i), alpha=0.2)
    unit = units.measure_unit(measure)
    ax.set_xlabel("trial in condition (test trials 1, 2, ...; familiarisation at 0 and below)"
                  if len(fam) else "test trial in condition")
    ax.set_ylabel(units.measure_label(measure) + (f" ({unit})" if unit else ""))
    ax.legend(frameon=False, fontsize=8)
    ax.set_title("Learning curves: mean and 95% CI over participants (successful trials)", fontsize=9)
    return fig


def _runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """(start, stop, label) of each run of equal labels."""
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    cut = np.flatnonzero(np.diff(labels) != 0) + 1
    starts = np.r_[0, cut]
    stops = np.r_[cut, labels.size]
    return [(int(a), int(b), int(labels[a])) for a, b in zip(starts, stops)]


def segmentation_timeline(truth, predicted, times, segments: list[str], *, title: str | None = None) -> Figure:
    """Ground truth (upper bar) above the predicted segmentation (lower bar) of one sequence, like
    the seed's Fig. 5. ``truth``/``predicted`` are integer segment ids per sample (-1: none),
    ``times`` the sample times in seconds, ``segments`` the names by id."""
    truth, predicted, times = (np.asarray(a) for a in (truth, predicted, times))
    if not (truth.shape == predicted.shape == times.shape):
        raise ValueError(f"truth, predicted and times differ in length: {truth.size}, {predicted.size}, {times.size}")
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
    fig.legend(handles=handles, loc="outside lower center", ncols=min(5, max(len(handles), 1)), fontsize=7,
               frameon=False)
    acc = float(np.mean(truth == predicted)) if truth.size else float("nan")
    ax.set_title(title or f"Segmentation: ground truth above prediction (frame accuracy {acc:.3f})", fontsize=9)
    return fig


def latency_figure(latency: pd.DataFrame) -> Figure:
    """Distribution of the per-frame online time of each module, in milliseconds (box plots on a
    log axis, so sub-millisecond modules and the feature extractor share one axis)."""
    from .tables import latency_long

    long = latency_long(latency)
    mods = list(dict.fromkeys(long["module"]))
    data = [np.maximum(long.loc[long["module"] == m, "time_s"].to_numpy(float) * 1e3, 1e-4) for m in mods]
    wide = not ({"module", "time_s"} <= set(latency.columns))
    if wide:
        cols = [c for c in latency.columns if pd.api.types.is_numeric_dtype(latency[c]) and c != "frame"]
        mods.append("total")
        data.append(np.maximum(latency[cols].sum(axis=1).to_numpy(float) * 1e3, 1e-4))
    fig = _figure(6.0, 0.6 + 0.45 * len(mods) + 1.0)
    ax = fig.add_subplot()
    ax.boxplot(data, orientation="horizontal", tick_labels=mods, showfliers=True, flierprops=dict(ms=2))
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
