"""Train the study's segmenter: ``study fit study=NAME demos=DIR [segmenter=fast|paper]``.

Reads every successful demonstration in ``demos`` (trial files from ``study demos``), fits the
seed's hierarchical transition state clustering (visual GMM, then kinematic GMMs inside each
visual cluster, k by silhouette) and saves it as ``<storage.root>/<study>/segmenter.pt`` with its
config, a fingerprint of its training data and the library versions, plus a readable summary
``segmenter.json`` (chosen k's, training time). An existing model is replaced only with
``overwrite=true``. All demonstrations in the folder are training data here; ``study evaluate``
measures accuracy on held-out demonstrations.

Progress (backbone epochs, feature frames, autoencoder epochs, k candidates: k of n, elapsed,
time left) shows as bars on a terminal and as a plain line every few seconds otherwise;
``quiet=true`` turns it off.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from omegaconf import MISSING

from contracts.errors import require
from study.errors import UserError
from study.storage.config import StorageConfig, check_study_name

from contracts.files import model_file as _model_file


@dataclass
class FitConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    #: Folder of demonstrations (trial files from ``study demos``).
    demos: str = "demos"
    segmenter: Any = MISSING
    storage: StorageConfig = MISSING
    #: Segmentation method (the seed's hierarchical transition state clustering).
    method: str = "hierarchical"
    #: Model file (default ``<storage.root>/<study>/segmenter.pt``).
    out: Optional[str] = None
    #: Replace the study's existing model.
    overwrite: bool = False
    #: Torch threads.
    threads: int = 2
    #: No progress display (bars on a terminal, a line every few seconds otherwise).
    quiet: bool = False

    def __post_init__(self) -> None:
        require(bool(self.study), "study", self.study, "required: study=NAME")
        check_study_name(self.study)
        require(self.threads >= 1, "threads", self.threads, "must be >= 1")


def register(cs) -> None:
    cs.store(name="base_fit", node=FitConfig)


def model_file(cfg) -> Path:
    return _model_file(cfg.storage.root, cfg.study, cfg.out)


def run(cfg: FitConfig) -> Path:
    import torch

    from segmenter import Segmenter, SegmenterError
    from study.demodata import load_demonstrations
    from study.progress import Reporter

    torch.set_num_threads(cfg.threads)
    path = model_file(cfg)
    if path.exists() and not cfg.overwrite:
        raise UserError(f"{path} exists; pass overwrite=true to replace the study's model")
    demos, segments, skipped = load_demonstrations(cfg.demos, frames=cfg.segmenter.visual.enabled)
    print(f"fitting {cfg.method} ({cfg.segmenter.preset} preset) on {len(demos)} demonstrations"
          f"{f' ({len(skipped)} unsuccessful skipped)' if skipped else ''}", flush=True)
    t0 = time.perf_counter()
    try:
        with Reporter("fit", quiet=cfg.quiet) as rep:
            model = Segmenter(cfg.segmenter, method=cfg.method).fit(demos, segments,
                                                                    progress=rep.callback())
    except (SegmenterError, ValueError) as exc:
        raise UserError(str(exc).splitlines()[0]) from None
    seconds = time.perf_counter() - t0
    summary = save_study_model(model, path, demos_folder=cfg.demos, fit_wall_s=seconds)
    ks = {k: v for k, v in summary.items() if "k" in k.split("_")}
    print(f"saved {path} in {seconds:.1f} s; chosen: {ks}", flush=True)
    return path


def save_study_model(model, path: Path, *, demos_folder, fit_wall_s: float,
                     **extra) -> dict:
    """Save a fitted segmenter as a study's model (``segmenter.pt``) with its readable summary
    (``segmenter.json``: chosen k's, fingerprint, training demonstrations, time). The caller has
    decided that replacing an existing model is allowed."""
    from segmenter import save_model

    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        path.unlink()
    save_model(model, path)
    summary = {**_plain(model.summary()), "fingerprint": model.fingerprint_,
               "training_demonstrations": model.train_names_, "fit_wall_s": fit_wall_s,
               "demos_folder": str(demos_folder), **extra}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=1))
    os.replace(tmp, path.with_suffix(".json"))
    return summary


def _plain(d: dict) -> dict:
    import numpy as np

    out = {}
    for k, v in d.items():
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        out[k] = v
    return out
