"""Segmentation metrics, as defined in the MS-TCN evaluation code (after Lea et al.).

Scales: frame accuracy 0-1; edit score and F1@tau 0-100; transition precision and recall 0-1;
NMI 0-1 (scikit-learn's arithmetic normalisation).

Aggregation over sequences (demonstrations): :func:`f1_at` sums true positives, false positives
and false negatives over all sequences before computing F1 (as MS-TCN); :func:`f1_per_sequence`
gives one F1 per sequence (for means and SDs over demonstrations). The edit score is per sequence
(MS-TCN averages it). Transition detection (as the ``ruptures`` package): a true transition is
found when an unused predicted transition lies within ``+- tolerance_s`` seconds; each prediction
is used at most once (greedy in time order, which is an optimal matching for equal windows on a
line); :func:`transition_scores` sums matches over sequences, and precision (recall) is NaN where
there is no predicted (true) transition.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np


def frame_accuracy(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Correct frames / frames (0-1)."""
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    if y_true.shape != y_pred.shape:
        raise ValueError(f"y_true has shape {y_true.shape}, y_pred {y_pred.shape}")
    if len(y_true) == 0:
        raise ValueError("frame accuracy of an empty sequence is undefined")
    return float(np.mean(y_true == y_pred))


def segments_of(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of equal labels: (label, start, end) arrays, ``end`` exclusive."""
    y = np.asarray(labels)
    if len(y) == 0:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0, int)
    change = np.flatnonzero(y[1:] != y[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(y)]])
    return y[starts], starts, ends


def levenshtein(a: Sequence, b: Sequence) -> int:
    """Edit distance (insertions, deletions, substitutions, each cost 1)."""
    a, b = list(a), list(b)
    prev = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        cur = [i] + [0] * len(b)
        for j, yb in enumerate(b, 1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (x != yb))
        prev = cur
    return prev[-1]


def edit_score(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """100 * (1 - Levenshtein(P, Y) / max(|P|, |Y|)) over the collapsed label sequences."""
    p, y = segments_of(y_pred)[0], segments_of(y_true)[0]
    m = max(len(p), len(y))
    return 100.0 if m == 0 else float(100.0 * (1.0 - levenshtein(p, y) / m))


def f1_counts(y_true: np.ndarray, y_pred: np.ndarray, tau: float) -> tuple[int, int, int]:
    """(tp, fp, fn) of one sequence at IoU threshold ``tau`` (MS-TCN's ``f_score``)."""
    pl, ps, pe = segments_of(y_pred)
    tl, ts, te = segments_of(y_true)
    hits = np.zeros(len(tl), bool)
    tp = fp = 0
    for lab, s, e in zip(pl, ps, pe):
        inter = np.minimum(e, te) - np.maximum(s, ts)
        union = np.maximum(e, te) - np.minimum(s, ts)
        iou = (inter / union) * (tl == lab)
        if len(iou) == 0:
            fp += 1
            continue
        idx = int(np.argmax(iou))
        if iou[idx] >= tau and not hits[idx]:
            tp += 1
            hits[idx] = True
        else:
            fp += 1
    return tp, fp, int(len(tl) - hits.sum())


def _f1(tp: int, fp: int, fn: int) -> float:
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    return 0.0 if precision + recall == 0 else 100.0 * 2 * precision * recall / (precision + recall)


def f1_at(y_true: Sequence[np.ndarray], y_pred: Sequence[np.ndarray], tau: float) -> float:
    """F1@tau (0-100) with tp/fp/fn summed over all sequences (MS-TCN)."""
    tp = fp = fn = 0
    for t, p in zip(y_true, y_pred):
        a, b, c = f1_counts(t, p, tau)
        tp, fp, fn = tp + a, fp + b, fn + c
    return _f1(tp, fp, fn)


def f1_per_sequence(y_true: np.ndarray, y_pred: np.ndarray, tau: float) -> float:
    """F1@tau (0-100) of one sequence."""
    return _f1(*f1_counts(y_true, y_pred, tau))


def transition_times(labels: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, list]:
    """Times (the first frame of each new segment) and (from, to) pairs of a label sequence."""
    labels = np.asarray(labels)
    idx = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    return np.asarray(t)[idx], [(int(labels[i - 1]), int(labels[i])) for i in idx]


def match_transitions(true_t: np.ndarray, pred_t: np.ndarray, tolerance_s: float,
                      true_kind: Optional[list] = None, pred_kind: Optional[list] = None
                      ) -> tuple[int, list[tuple[int, int]]]:
    """Greedy one-to-one matching in time order; with kinds, only equal kinds match.

    Returns (number of matches, list of (true index, predicted index))."""
    order_t = np.argsort(true_t, kind="stable")
    order_p = np.argsort(pred_t, kind="stable")
    used = np.zeros(len(pred_t), bool)
    pairs = []
    for i in order_t:
        for j in order_p:
            if used[j] or pred_t[j] < true_t[i] - tolerance_s:
                continue
            if pred_t[j] > true_t[i] + tolerance_s:
                break
            if true_kind is not None and pred_kind is not None and true_kind[i] != pred_kind[j]:
                continue
            used[j] = True
            pairs.append((int(i), int(j)))
            break
    return len(pairs), pairs


def transition_scores(y_true: Sequence[np.ndarray], y_pred: Sequence[np.ndarray],
                      times: Sequence[np.ndarray], tolerance_s: float,
                      match_kinds: bool = False) -> dict:
    """Transition precision and recall (0-1) within ``tolerance_s`` seconds, summed over
    sequences; also the delays (predicted - true, s) of the matched transitions."""
    tp = n_pred = n_true = 0
    delays: list[float] = []
    for yt, yp, t in zip(y_true, y_pred, times):
        tt, tk = transition_times(yt, t)
        pt, pk = transition_times(yp, t)
        m, pairs = match_transitions(tt, pt, tolerance_s, tk if match_kinds else None,
                                     pk if match_kinds else None)
        tp, n_pred, n_true = tp + m, n_pred + len(pt), n_true + len(tt)
        delays += [float(pt[j] - tt[i]) for i, j in pairs]
    return {"precision": tp / n_pred if n_pred else float("nan"),
            "recall": tp / n_true if n_true else float("nan"),
            "n_true": n_true, "n_pred": n_pred, "n_matched": tp, "delays": delays}


def nmi(y_true: np.ndarray, clusters: np.ndarray) -> float:
    """Normalized mutual information of cluster ids against labels (0-1)."""
    from sklearn.metrics import normalized_mutual_info_score   # scikit-learn: 1.4 s to import

    return float(normalized_mutual_info_score(np.asarray(y_true), np.asarray(clusters)))


def activation_scores(y_true: np.ndarray, y_pred: np.ndarray, t: np.ndarray,
                      targets: Sequence[int], tolerance_s: float) -> dict:
    """Closed-loop view of one trial: the assistance engages when the prediction enters a target
    segment. For each true entry into a target segment, the delay (s) to the first predicted entry
    into the same segment from ``tolerance_s`` before it until the true segment ends (missed if
    none); a predicted entry is a false activation when the true label then is another segment
    and no true entry into that segment lies within ``tolerance_s``."""
    y_true, y_pred, t = np.asarray(y_true), np.asarray(y_pred), np.asarray(t)
    targets = set(int(g) for g in targets)

    def entries(y):
        idx = [0] if len(y) and int(y[0]) in targets else []
        idx += [int(i) for i in np.flatnonzero(y[1:] != y[:-1]) + 1 if int(y[i]) in targets]
        return idx

    te, pe = entries(y_true), entries(y_pred)
    _, ts, tend = segments_of(y_true)
    end_of = {int(s): int(e) for s, e in zip(ts, tend)}
    delays, missed, used = [], 0, set()
    for i in te:
        g, end = int(y_true[i]), end_of[i]
        cand = [j for j in pe if j not in used and int(y_pred[j]) == g
                and t[j] >= t[i] - tolerance_s and j < end]
        if cand:
            used.add(cand[0])
            delays.append(float(t[cand[0]] - t[i]))
        else:
            missed += 1
    false = 0
    for j in pe:
        g = int(y_pred[j])
        if int(y_true[j]) != g and not any(int(y_true[i]) == g and abs(t[i] - t[j]) <= tolerance_s
                                           for i in te):
            false += 1
    return {"delays": delays, "missed": missed, "false_activations": false,
            "n_true_entries": len(te), "n_pred_entries": len(pe)}
