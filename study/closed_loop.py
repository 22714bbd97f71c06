"""Closed-loop segmentation measured in a study's own assisted trials, where the ground truth is
known: online frame accuracy, the delay from each true transition into a targeted segment to the
assistance engaging, early and false activations, and the per-frame latency of every frame the
segmenter read.

The assistance engages when the segment the controller is given (``predicted``, at the
simulation rate, after the configured latency) enters a targeted segment from an untargeted one.
Timing uses the same tolerance as the offline transition scores (``segmenter.evaluation.
tolerance_s``, 1 s by default; :func:`segmenter.metrics.activation_scores`):

- ``activation_delay_s``: per trial the median, over true entries into an engaging segment, of
  (engagement time - true start); negative where the assistance engaged up to ``tolerance_s``
  early; an entry it never engaged for is ``missed_activations``;
- ``early_activations``: engagements in another segment that a true entry into the engaged
  segment follows within the tolerance (the end of return_centre read as reach_right);
- ``false_activations``: every other engagement outside its segment: no true entry into it
  follows within the tolerance, so the assistance acts in the middle of a wrong segment, or
  after its segment has ended.

Every engagement is therefore on time (in its segment), early or false.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from segmenter.metrics import activation_scores
from contracts.labels import GRASP_SEGMENTS, PLACE_SEGMENTS
from study.trialfile import read_trial

TARGETED = sorted(GRASP_SEGMENTS | PLACE_SEGMENTS)
#: Entering these segments engages the assistance anew (1 and 6 continue 0 and 5).
ENGAGING = (0, 3, 5, 8)
MODULES = ("features", "standardization", "prediction", "delivery")
#: segmenter.evaluation.tolerance_s's default; the report passes the evaluation's own.
DEFAULT_TOLERANCE_S = 1.0


def activation_measures(labels: np.ndarray, predicted: np.ndarray, t: np.ndarray,
                        tolerance_s: float = DEFAULT_TOLERANCE_S) -> dict:
    """Delay, missed, early and false activations of one trial (see the module docstring) from
    its true and controller-given segments at the simulation rate."""
    labels, predicted, t = np.asarray(labels), np.asarray(predicted), np.asarray(t, float)
    timing = activation_scores(labels, predicted, t, ENGAGING, tolerance_s)
    on = np.isin(predicted, TARGETED)
    onsets = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    entry = np.r_[True, labels[1:] != labels[:-1]]
    early = false = 0
    for j in onsets:
        g = predicted[j]
        if labels[j] == g:  # on time, or late within the segment (its delay says how late)
            continue
        ahead = entry & (labels == g) & (t >= t[j]) & (t - t[j] <= tolerance_s)
        if ahead.any():
            early += 1
        else:
            false += 1
    delays = timing["delays"]
    return {"activation_delay_s": float(np.median(delays)) if delays else np.nan,
            "missed_activations": int(timing["missed"]), "activations": int(len(onsets)),
            "early_activations": early, "false_activations": false}


def trial_closed_loop(path: Path, tolerance_s: float = DEFAULT_TOLERANCE_S
                      ) -> tuple[dict, pd.DataFrame]:
    """(one row of closed-loop measures, per-frame latency rows) for one assisted trial file."""
    rec = read_trial(path, skip=("frames",))
    a, m = rec.arrays, rec.manifest
    fl, fp = a["frame_labels"], a["frame_predicted"]
    read = fp >= 0
    row = {
        "trial_file": str(path), "trial_id": m["trial_id"],
        "frames_read": int(read.sum()),
        "accuracy": float(np.mean(fp[read] == fl[read])) if read.any() else np.nan,
        **activation_measures(a["labels"], a["predicted"], a["t"], tolerance_s),
    }
    timings = pd.DataFrame(a["seg_timings"][read], columns=list(MODULES))
    timings["trial_id"] = m["trial_id"]
    return row, timings


def study_closed_loop(study_folder: Path, trials: pd.DataFrame,
                      tolerance_s: float = DEFAULT_TOLERANCE_S
                      ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Closed-loop rows and per-frame latencies over a study's segmenter-driven trials."""
    rows, lat = [], []
    files = trials.trial_file.astype(object).where(trials.trial_file.notna(), "").astype(str)
    sel = files[(trials.condition == "assisted").to_numpy() & (files != "").to_numpy()]
    for f in sel:
        path = Path(study_folder) / f
        if not path.is_file():  # an imported study without its trial files
            continue
        r, t = trial_closed_loop(path, tolerance_s)
        rows.append(r)
        lat.append(t)
    cl = pd.DataFrame(rows)
    latency = pd.concat(lat, ignore_index=True) if lat else pd.DataFrame(columns=MODULES)
    return cl, latency
