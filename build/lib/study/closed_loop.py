"""Closed-loop segmentation measured in a study's own assisted trials, where the ground truth is
known: online frame accuracy, the delay from each true transition into a targeted segment to the
assistance engaging, false activations, and the per-module latency of every frame the segmenter
read."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from study.labels import GRASP_SEGMENTS, PLACE_SEGMENTS
from study.trialfile import read_trial

TARGETED = sorted(GRASP_SEGMENTS | PLACE_SEGMENTS)
#: Entering these segments engages the assistance anew (1 and 6 continue 0 and 5).
ENGAGING = (0, 3, 5, 8)
MODULES = ("features", "standardization", "prediction", "delivery")


def trial_closed_loop(path: Path) -> tuple[dict, pd.DataFrame]:
    """(one row of closed-loop measures, per-frame latency rows) for one assisted trial file."""
    rec = read_trial(path, skip=("frames",))
    a, m = rec.arrays, rec.manifest
    fl, fp = a["frame_labels"], a["frame_predicted"]
    read = fp >= 0
    t, labels, active = a["t"], a["labels"], a["assist_active"].astype(bool)
    delays = []
    starts = [0] + [i for i in range(1, len(labels)) if labels[i] != labels[i - 1]]
    for i in starts:
        if labels[i] not in ENGAGING:
            continue
        j = np.flatnonzero(active[i:])
        if len(j):
            end = i + j[0]
            # engagement must happen while the segment lasts to count
            if np.all(labels[i:end + 1] == labels[i]) or labels[i] in (0, 5):
                delays.append(float(t[end] - (t[i] if i else 0.0)))
    onsets = np.flatnonzero(active & ~np.r_[False, active[:-1]])
    false = int(sum(labels[k] not in TARGETED for k in onsets))
    row = {
        "trial_file": str(path), "trial_id": m["trial_id"],
        "frames_read": int(read.sum()),
        "accuracy": float(np.mean(fp[read] == fl[read])) if read.any() else np.nan,
        "activation_delay_s": float(np.median(delays)) if delays else np.nan,
        "activations": int(len(onsets)), "false_activations": false,
    }
    timings = pd.DataFrame(a["seg_timings"][read], columns=list(MODULES))
    timings["trial_id"] = m["trial_id"]
    return row, timings


def study_closed_loop(study_folder: Path, trials: pd.DataFrame) -> tuple[pd.DataFrame,
                                                                         pd.DataFrame]:
    """Closed-loop rows and per-frame latencies over a study's segmenter-driven trials."""
    rows, lat = [], []
    files = trials.trial_file.astype(object).where(trials.trial_file.notna(), "").astype(str)
    sel = files[(trials.condition == "assisted").to_numpy() & (files != "").to_numpy()]
    for f in sel:
        path = Path(study_folder) / f
        if not path.is_file():  # an imported study without its trial files
            continue
        r, t = trial_closed_loop(path)
        rows.append(r)
        lat.append(t)
    cl = pd.DataFrame(rows)
    latency = pd.concat(lat, ignore_index=True) if lat else pd.DataFrame(columns=MODULES)
    return cl, latency
