"""A trial's closed-loop segmentation measures, from its arrays: online frame accuracy, the delay
from each true transition into a targeted segment to the assistance engaging, and early, false
and missed activations (definitions: ``study.closed_loop``). Computed when the trial ends
(``study.sim.measures``), with the study's transition tolerance."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Mapping

import numpy as np

from contracts.labels import GRASP_SEGMENTS, PLACE_SEGMENTS

TARGETED = sorted(GRASP_SEGMENTS | PLACE_SEGMENTS)
#: Entering these segments engages the assistance anew (1 and 6 continue 0 and 5).
ENGAGING = (0, 3, 5, 8)
#: segmenter.evaluation.tolerance_s's default; a study evaluated with another uses its own.
DEFAULT_TOLERANCE_S = 1.0


def activation_measures(labels: np.ndarray, predicted: np.ndarray, t: np.ndarray,
                        tolerance_s: float = DEFAULT_TOLERANCE_S) -> dict:
    """Delay, missed, early and false activations of one trial (definitions: ``study.closed_loop``)
    from its true and controller-given segments at the simulation rate.

    Parameters
    ----------
    labels, predicted : ndarray of int
        True and controller-given segment per control step (-1: none given).
    t : ndarray of float
        Time of each step, s.
    tolerance_s : float
        The transition tolerance, s.

    Returns
    -------
    dict
        ``activation_delay_s`` (NaN without a delay), ``missed_activations``, ``activations``,
        ``early_activations``, ``false_activations``.
    """
    from segmenter.metrics import activation_scores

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


@dataclass(frozen=True)
class ClosedLoopMeasures:
    """One trial's closed-loop measures (definitions: ``study.closed_loop``), with the tolerance
    they used.

    ``accuracy`` (over the frames the online segmenter read) and ``activation_delay_s`` are NaN
    where undefined.
    """

    tolerance_s: float
    frames_read: int
    accuracy: float
    activation_delay_s: float
    missed_activations: int
    activations: int
    early_activations: int
    false_activations: int

    @classmethod
    def of(cls, arrays: Mapping[str, np.ndarray],
           tolerance_s: float = DEFAULT_TOLERANCE_S) -> "ClosedLoopMeasures":
        """The measures of a trial from its arrays.

        Parameters
        ----------
        arrays : mapping of str to ndarray
            The trial's arrays (at least :data:`study.closed_loop.ARRAYS` but ``seg_timings``).
        tolerance_s : float
            The transition tolerance, s.

        Returns
        -------
        ClosedLoopMeasures
        """
        fl, fp = arrays["frame_labels"], arrays["frame_predicted"]
        read = fp >= 0
        return cls(tolerance_s=float(tolerance_s), frames_read=int(read.sum()),
                   accuracy=float(np.mean(fp[read] == fl[read])) if read.any() else np.nan,
                   **activation_measures(arrays["labels"], arrays["predicted"], arrays["t"],
                                         tolerance_s))

    def row(self) -> dict:
        """The report's columns (the tolerance aside), in its order."""
        d = asdict(self)
        del d["tolerance_s"]
        return d

    def to_json(self) -> dict:
        """As stored with the trial's metrics: plain JSON, NaN as null."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v)
                for k, v in asdict(self).items()}

    @classmethod
    def from_json(cls, d: Mapping) -> "ClosedLoopMeasures":
        """Back from :meth:`to_json`."""
        return cls(**{k: (np.nan if d[k] is None else d[k]) for k in cls.__dataclass_fields__})
