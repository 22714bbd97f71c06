"""Test data for the report tests: a validity-protocol study (four conditions, a balanced Latin
square, familiarisation of unassisted only), a study whose every trial failed, and the
segmentation inputs a report takes. A plain module with a unique name (not conftest)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis.report import write_report
from analysis.schema import TLX_SCALES, TLX_WEIGHTS, tlx_scores

#: The validity protocol's test orders for participant indices 0-3 (a balanced Latin square).
VALIDITY_ORDERS = (("unassisted", "placebo", "wrong_target", "assisted_oracle"),
                   ("placebo", "assisted_oracle", "unassisted", "wrong_target"),
                   ("assisted_oracle", "wrong_target", "placebo", "unassisted"),
                   ("wrong_target", "unassisted", "assisted_oracle", "placebo"))
EFFECT_S = {"unassisted": 0.0, "placebo": 0.5, "assisted_oracle": -10.0, "wrong_target": 4.0}
#: The validity protocol as a study's sessions store it (protocols/protocol/validity.yaml).
VALIDITY_PROTOCOL = {
    "name": "validity", "counterbalance": "latin_square", "same_trials_across_conditions": True,
    "trial_seeds": "shared",
    "blocks": [{"phase": "familiarisation", "condition": "unassisted", "trials": 2, "tlx": False},
               *({"phase": "test", "condition": c, "trials": 3, "tlx": True}
                 for c in VALIDITY_ORDERS[0])],
    "tlx": {"resolution": "step5", "weighting": "weighted", "record": "scales"},
}


def validity_study(n: int = 4, *, seed: int = 0, fail_all: bool = False, synthetic: bool = True
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Trials and TLX tables of ``n`` participants under the validity protocol: 2 unassisted
    familiarisation trials, then 3 test trials in each of four conditions; one TLX form per test
    block. ``fail_all``: every trial times out."""
    rng = np.random.default_rng(seed)
    trows, frows = [], []
    for i in range(n):
        pid = f"P{i + 1:02d}"
        base = rng.normal(50.0, 5.0)
        blocks = ([("familiarisation", "unassisted", 2)]
                  + [("test", c, 3) for c in VALIDITY_ORDERS[i % 4]])
        for b, (phase, cond, k) in enumerate(blocks, 1):
            for t in range(1, k + 1):
                ok = not fail_all
                trows.append(dict(
                    study="v", participant=pid, session=1, block=b, phase=phase, condition=cond,
                    trial=t, attempt=1, peg_from=0, peg_to=3, outcome="success" if ok else "failed",
                    reason="completed" if ok else "timeout",
                    completion_time_s=base + EFFECT_S[cond] + rng.normal(0, 3) if ok else np.nan,
                    synthetic=synthetic, trial_file=f"trials/{pid}/b{b}t{t}.trial.zip",
                    drops=float(rng.poisson(0.4)), regrasps=float(rng.poisson(0.8)),
                    grasp_orientation_error_rad=abs(rng.normal(0.1, 0.03)) if ok else np.nan,
                    path_length_m=abs(rng.normal(0.5, 0.05)) if ok else np.nan))
            if phase == "test":
                ratings = np.clip(np.round((50 + EFFECT_S[cond] + rng.normal(0, 8, 6)) / 5) * 5,
                                  0, 100)
                weights = np.array([5, 4, 3, 2, 1, 0])
                wwl, raw = tlx_scores(ratings, weights)
                frows.append(dict(study="v", participant=pid, block=b, condition=cond,
                                  **dict(zip(TLX_SCALES, ratings)),
                                  **dict(zip(TLX_WEIGHTS, weights)), wwl=float(wwl),
                                  raw_tlx=float(raw), entry="1", synthetic=synthetic))
    return pd.DataFrame(trows), pd.DataFrame(frows)


def segmentation_inputs(rng: np.random.Generator | None = None) -> dict:
    """What ``study report`` passes as ``segmentation``: an evaluation's per-sequence scores
    (every metric ``study evaluate`` writes), its per-frame latency, the closed loop and the live
    latency of the study's assisted trials, and a timeline."""
    rng = np.random.default_rng(1) if rng is None else rng
    rows = []
    for method in ("hierarchical", "gripper_rule"):
        for split in ("train", "test"):
            for k in range(3):
                rows.append(dict(preset="fast", method=method, decoding="online", split=split,
                                 fold=0, demo=f"d{k}", n_frames=300,
                                 accuracy=rng.uniform(0.8, 0.95), edit=rng.uniform(60, 90),
                                 f1_10=rng.uniform(60, 90), f1_25=rng.uniform(50, 80),
                                 f1_50=rng.uniform(30, 60),
                                 transition_precision=rng.uniform(0.5, 1),
                                 transition_recall=rng.uniform(0.5, 1), n_true_transitions=8,
                                 n_pred_transitions=int(rng.integers(6, 12))))
    modules = ("features", "standardization", "prediction", "delivery")
    latency = pd.DataFrame({f"{m}_s": rng.gamma(4, 1e-3 if m == "features" else 1e-5, 400)
                            for m in modules})
    live = pd.DataFrame({m: rng.gamma(4, 4e-3 if m == "features" else 4e-5, 600) for m in modules})
    live["trial_id"] = "P01 session 1 block 2 trial 1 attempt 1"
    closed = pd.DataFrame({"trial_file": [f"trials/P01/t{i}.trial.zip" for i in range(4)],
                           "frames_read": [317.0, 317.0, 290.0, np.nan],
                           "accuracy": rng.uniform(0.8, 0.9, 4),
                           "activation_delay_s": rng.uniform(0, 0.3, 4),
                           "missed_activations": [0, 1, 0, 0], "activations": [12, 13, 11, 12],
                           "early_activations": [1, 0, 0, 2], "false_activations": [3, 2, 4, 1]})
    truth = np.repeat(np.arange(9), 10)
    return dict(model="segmenter.pt: preset fast", accuracy=pd.DataFrame(rows), latency=latency,
                live_latency=live, closed_loop=closed,
                timeline=dict(truth=truth, predicted=np.roll(truth, 2),
                              times=np.arange(truth.size) / 10,
                              segments=[f"s{i}" for i in range(9)]))


VALIDITY_PROVENANCE = dict(study="v", protocol="validity", code_version="0123abc",
                           segmenter_model="segmenter.pt")


def validity_report(tmp_path_factory) -> Path:
    """The report of :func:`validity_study` (four participants, with :func:`segmentation_inputs`
    and the stored protocol), written once per test session and shared by the modules that read
    it (they never change it)."""
    out = tmp_path_factory.getbasetemp() / "validity-report"
    if not (out / "report.md").exists():
        t, f = validity_study(4)
        write_report(out, t, f, VALIDITY_PROVENANCE, segmentation_inputs(),
                     protocol=VALIDITY_PROTOCOL)
    return out
