"""The names of the files inside a study's folder (``<storage.root>/<study>/``), shared by the verbs
that write them and the ones that read them: the database and trial files (``study run``), the
segmenter model (``study fit``, read by ``study run`` and ``study report``) and the evaluation
(``study evaluate``, read by ``study report``); and the study's report folder
(``reports/<study>/``: ``study report``, with ``study power``'s and ``study calibrate``'s
sections in their subfolders)."""
from __future__ import annotations

from pathlib import Path

#: The study's SQLite database.
DB_NAME = "study.sqlite"
#: Folder of the trial files, one subfolder per participant.
TRIALS_DIR = "trials"
#: The segmenter model driving assisted trials.
MODEL_FILE = "segmenter.pt"
#: The segmenter evaluation's folder.
EVALUATION_DIR = "evaluation"
#: Stage wall times of the main job.
MAIN_TIMINGS = "main_timings.json"


class EvaluationFiles:
    """The files of ``study evaluate`` inside :data:`EVALUATION_DIR`."""

    #: Table I: frame accuracy, edit, F1, transitions, per method and split.
    TABLE1 = "table1.csv"
    #: The same, one row per demonstration.
    PER_SEQUENCE = "per_sequence.csv"
    #: The k's each fit chose.
    SELECTION = "selection.csv"
    #: Table II: online latency per module.
    LATENCY = "latency.csv"
    #: Online latency per frame.
    ONLINE_LATENCY = "online_latency.csv"
    #: Predicted and true segments of the held-out demonstrations (figures).
    TIMELINE = "timeline.json"
    #: Split, tolerance, machine and timings of the evaluation.
    SUMMARY = "summary.json"


def model_file(root: str | Path, study: str, override: str | None = None) -> Path:
    """The study's model file, or ``override`` when one is given."""
    return Path(override) if override else Path(root) / study / MODEL_FILE


def evaluation_dir(root: str | Path, study: str) -> Path:
    """The study's evaluation folder."""
    return Path(root) / study / EVALUATION_DIR


#: The folder of the reports, one subfolder per study (relative to where the verb runs).
REPORTS_DIR = "reports"
#: ``study power``'s subfolder of a study's report folder (read into ``study report``).
POWER_DIR = "power"
#: ``study calibrate``'s subfolder of a study's report folder.
CALIBRATE_DIR = "calibrate"


def report_dir(study: str, out: str | None = None, section: str | None = None) -> Path:
    """``out`` when given, else ``reports/<study>`` (with ``section``: its subfolder)."""
    if out:
        return Path(out)
    base = Path(REPORTS_DIR) / study
    return base / section if section else base
