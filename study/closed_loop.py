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

A trial's measures (:class:`ClosedLoopMeasures`) are computed once, when it ends, with the
study's tolerance (:func:`study_tolerance`), and stored with its metrics (``closed_loop``) together
with that tolerance. The report (:func:`study_closed_loop`) reads the stored measures; for a trial
stored without them, or with another tolerance, it computes them from the trial file.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional

from contracts.files import EVALUATION_DIR
from contracts.files import EvaluationFiles as EF
from study.sim.activations import DEFAULT_TOLERANCE_S, ClosedLoopMeasures
from study.trialfile import read_manifest, read_trial

if TYPE_CHECKING:  # pandas is imported where a table is built
    import pandas as pd

MODULES = ("features", "standardization", "prediction", "delivery")
#: The arrays the measures and the per-frame latencies are computed from.
ARRAYS = ("labels", "predicted", "t", "frame_labels", "frame_predicted", "seg_timings")


def study_tolerance(study_folder: str | Path) -> float:
    """The study's transition tolerance: its ``study evaluate`` summary's ``tolerance_s``, else
    :data:`DEFAULT_TOLERANCE_S`.

    Parameters
    ----------
    study_folder : path-like
        ``<storage.root>/<study>``.

    Returns
    -------
    float
    """
    summary = Path(study_folder) / EVALUATION_DIR / EF.SUMMARY
    if not summary.exists():
        return DEFAULT_TOLERANCE_S
    return tolerance_of(json.loads(summary.read_text()))


def tolerance_of(evaluation_summary: Optional[Mapping]) -> float:
    """The tolerance an evaluation summary names (:data:`DEFAULT_TOLERANCE_S` when none)."""
    return float((evaluation_summary or {}).get("tolerance_s", DEFAULT_TOLERANCE_S))


def stored_measures(store) -> dict[str, dict]:
    """The closed-loop measures stored with each trial of a study, by trial file.

    Parameters
    ----------
    store : study.storage.StudyStore

    Returns
    -------
    dict
        ``trial_file -> ClosedLoopMeasures.to_json()`` for the trials stored with them.
    """
    out = {}
    for s in store.sessions():
        for r in store.trials(s.id):
            cl = json.loads(r["metrics_json"] or "{}").get("closed_loop")
            if r["trial_file"] and cl is not None:
                out[r["trial_file"]] = cl
    return out


def trial_closed_loop(path: Path, tolerance_s: float = DEFAULT_TOLERANCE_S,
                      stored: Optional[Mapping] = None) -> tuple[dict, pd.DataFrame]:
    """(one row of closed-loop measures, per-frame latency rows) for one assisted trial file.

    Parameters
    ----------
    path : Path
        The trial file.
    tolerance_s : float
        The transition tolerance, s.
    stored : mapping, optional
        The measures stored when the trial ended (:meth:`ClosedLoopMeasures.to_json`); used when
        they were computed with ``tolerance_s``, else the measures come from the file.

    Returns
    -------
    tuple
        The row (``trial_file``, ``trial_id`` and :meth:`ClosedLoopMeasures.row`) and the
        per-frame latencies (:data:`MODULES`, ``trial_id``) of the frames the segmenter read.
    """
    import pandas as pd

    measures = None
    if stored is not None and stored.get("tolerance_s") == float(tolerance_s):
        measures = ClosedLoopMeasures.from_json(stored)
    names = ("frame_predicted", "seg_timings") if measures is not None else ARRAYS
    manifest = read_manifest(path)
    a = read_trial(path, skip=tuple(n for n in manifest["arrays"] if n not in names)).arrays
    if measures is None:
        measures = ClosedLoopMeasures.of(a, tolerance_s)
    row = {"trial_file": str(path), "trial_id": manifest["trial_id"], **measures.row()}
    read = a["frame_predicted"] >= 0
    timings = pd.DataFrame(a["seg_timings"][read], columns=list(MODULES))
    timings["trial_id"] = manifest["trial_id"]
    return row, timings


def study_closed_loop(study_folder: Path, trials: pd.DataFrame,
                      tolerance_s: float = DEFAULT_TOLERANCE_S,
                      stored: Optional[Mapping[str, Mapping]] = None
                      ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Closed-loop rows and per-frame latencies over a study's segmenter-driven trials.

    Every trial file read is first checked against the SHA-256 its row recorded: a file that is
    missing, changed since its commit or unreadable is left out, and named in the third table.
    (An imported study without any of its trial files has nothing to read and nothing left out.)

    Parameters
    ----------
    study_folder : Path
        The study's folder (trial files are relative to it).
    trials : DataFrame
        The study's trials table.
    tolerance_s : float
        The transition tolerance, s.
    stored : mapping, optional
        :func:`stored_measures` of the study.

    Returns
    -------
    tuple of DataFrame
        One row per assisted trial with a file; the per-frame latencies; the trials left out
        (``trial_file``, ``reason``).
    """
    import pandas as pd

    from study.storage.verification import check_trial_file

    stored = stored or {}
    rows, lat, left_out = [], [], []
    files = trials.trial_file.astype(object).where(trials.trial_file.notna(), "").astype(str)
    sums = trials["file_sha256"] if "file_sha256" in trials.columns else \
        pd.Series([None] * len(trials), index=trials.index)
    assisted = (trials.condition == "assisted").to_numpy() & (files != "").to_numpy()
    chosen = [(f, s) for f, s, a in zip(files, sums, assisted) if a]
    if chosen and not any((Path(study_folder) / f).is_file() for f, _ in chosen):
        chosen = []  # an imported study without its trial files
    for f, sha in chosen:
        path = Path(study_folder) / f
        problem = check_trial_file(path, None if pd.isna(sha) or sha == "" else str(sha),
                                   arrays=False)
        if problem is None:
            try:
                r, t = trial_closed_loop(path, tolerance_s, stored.get(f))
            except Exception as exc:  # noqa: BLE001 - an unreadable file is the file's
                problem = ("unreadable "
                           f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})")
        if problem is not None:
            left_out.append({"trial_file": f, "reason": problem})
            continue
        rows.append(r)
        lat.append(t)
    cl = pd.DataFrame(rows)
    latency = pd.concat(lat, ignore_index=True) if lat else pd.DataFrame(columns=MODULES)
    return cl, latency, pd.DataFrame(left_out, columns=["trial_file", "reason"])
