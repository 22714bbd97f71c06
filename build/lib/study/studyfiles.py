"""Where a study's derived files live inside its folder (``<storage.root>/<study>/``): the
segmenter model written by ``study fit`` and read by ``study run`` and ``study report``, and the
evaluation written by ``study evaluate`` and read by ``study report``. One definition for all."""
from __future__ import annotations

from pathlib import Path

MODEL_FILE = "segmenter.pt"
EVALUATION_DIR = "evaluation"


def model_file(root: str | Path, study: str, override: str | None = None) -> Path:
    """The study's model file, or ``override`` when one is given."""
    return Path(override) if override else Path(root) / study / MODEL_FILE


def evaluation_dir(root: str | Path, study: str) -> Path:
    return Path(root) / study / EVALUATION_DIR
