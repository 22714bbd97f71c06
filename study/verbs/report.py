"""Write a study's report: ``study report study=NAME`` -> ``reports/NAME/`` (report.md, a
self-contained report.html, report.pdf printed from it by headless Chromium where it is
installed (``pdf=false``: none), figures as PNG and PDF, LaTeX tables, and the tidy CSV tables
every number came from).

Reads the study's records (trials, NASA-TLX forms), the segmenter's latest ``study evaluate``
results (``<study>/evaluation/``) and the closed-loop segmentation of the study's own assisted
trials, and the protocol the study's first session stored (for the report's methods). An
existing report is replaced only with ``overwrite=true``. When ``study power`` has
written ``power/`` into the report folder, its section (sample size by simulation) is included.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Optional

from omegaconf import MISSING

if TYPE_CHECKING:  # pandas is imported where a table is read (start-up stays light)
    import pandas as pd

from study.errors import UserError
from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_study

from contracts.files import EVALUATION_DIR, MODEL_FILE, POWER_DIR, report_dir
from contracts.files import EvaluationFiles as EF


@dataclass
class ReportConfig:
    #: The study's name: its records are under ``<storage.root>/<study>/``.
    study: Optional[str] = None
    storage: StorageConfig = MISSING
    #: Output folder (default ``reports/<study>``).
    out: Optional[str] = None
    #: Replace an existing report.
    overwrite: bool = False
    #: Include familiarisation trials in the statistics (default: test trials only).
    include_familiarisation: bool = False
    #: Also write report.pdf (headless Chromium; without it the report says so and has none).
    pdf: bool = True

    def __post_init__(self) -> None:
        require_study(self.study)


def register(cs) -> None:
    cs.store(name="base_report", node=ReportConfig)


def segmentation_inputs(folder: Path, trials: pd.DataFrame,
                        stored: Optional[dict] = None) -> Optional[dict]:
    """The segmentation part of the report: offline evaluation + closed loop (``stored``: the
    closed-loop measures recorded with the trials, ``study.closed_loop.stored_measures``)."""
    import pandas as pd

    from study.closed_loop import study_closed_loop, tolerance_of

    seg: dict = {}
    ev = folder / EVALUATION_DIR
    if (ev / EF.PER_SEQUENCE).exists():
        seg["accuracy"] = pd.read_csv(ev / EF.PER_SEQUENCE)
    if (ev / EF.SUMMARY).exists():
        summary = json.loads((ev / EF.SUMMARY).read_text())
        seg["model"] = summary.get("model", "")
        seg["evaluation"] = summary
    if (ev / EF.ONLINE_LATENCY).exists():
        seg["latency"] = pd.read_csv(ev / EF.ONLINE_LATENCY)
    if (ev / EF.TIMELINE).exists():
        seg["timeline"] = json.loads((ev / EF.TIMELINE).read_text())
    cl, live_latency, left_out = study_closed_loop(folder, trials, tolerance_s=tolerance_of(
        seg.get("evaluation")), stored=stored)
    from contracts.text import printable

    for r in left_out.itertuples():
        print(printable(f"study report: trial file {r.trial_file} left out of the closed-loop "
                        f"measures: {r.reason}; run 'study verify'"), file=sys.stderr)
    if len(left_out):
        seg["closed_loop_left_out"] = left_out
    if len(cl):
        seg["closed_loop"] = cl
        # the live per-frame times of this study's trials, beside the offline evaluation's if any
        seg["live_latency"] = live_latency
    return seg or None


def run(cfg: ReportConfig) -> Path:
    from analysis.report import write_report
    from analysis.schema import parse_flags
    from study.closed_loop import stored_measures

    study = require_study(cfg.study)
    out = report_dir(study, cfg.out)
    with open_store(cfg.storage, study, create=False) as store:
        from study.measures_read import trials_table

        trials = trials_table(store)
        tlx = store.tlx_table()
        sessions = store.sessions()
        protocol = _stored_protocol(store, sessions)
        imported = store.import_info()
        folder = store.folder
        stored = stored_measures(store)
        # imported tables may spell the flag true/false, 1/0 or yes/no (analysis.schema accepts all)
        synthetic = parse_flags(trials.synthetic).eq(True)
        n_people = int((~synthetic.groupby(trials.participant).first()).sum()) if len(trials) \
            else 0
    if not len(trials):
        raise UserError(f"study {study!r} has no recorded trials yet; run 'study run "
                        f"study={study} participant=ID' first")
    protocols = sorted({s.plan.get("protocol", "?") for s in sessions})
    model_file = folder / MODEL_FILE
    provenance = {
        "study": study,
        "protocol": ", ".join(protocols),
        "code_version": ", ".join(sorted({s.code_version for s in sessions})),
        "segmenter_model": _model_line(model_file),
        "participants": int(trials.participant.nunique()),
        "participant_kind": ("synthetic" if n_people == 0 else
                             "people" if n_people == trials.participant.nunique() else "mixed"),
        "sessions": len(sessions),
        "records": str(store.db_path),
    }
    if imported is not None:  # sessions were run elsewhere: say where the records came from
        provenance["protocol"] = "not on record (imported study)"
        provenance["code_version"] = f"imported with {imported['code_version']}"
        provenance["sessions"] = "run outside this harness"
        provenance["records"] = (f"{store.db_path}, imported {imported['imported_at']} by "
                                 f"{imported['actor']} from " + ", ".join(
                                     f"{v['path']} (sha256 {v['sha256'][:12]})"
                                     for k, v in imported["sources"].items() if "sha256" in v))
    seg = segmentation_inputs(folder, trials, stored)
    from analysis.print_pdf import PdfError, chromium_program

    pdf = bool(cfg.pdf)
    if pdf and chromium_program() is None:
        print("study report: report.pdf not written: Chromium is not installed (make setup "
              "installs Debian's chromium); pdf=false skips it", file=sys.stderr)
        pdf = False

    def write(pdf: bool) -> Path:
        return write_report(out, trials, tlx, provenance, segmentation=seg,
                            overwrite=cfg.overwrite,
                            phase=None if cfg.include_familiarisation else "test",
                            power_section=_power_section(out), protocol=protocol, pdf=pdf)

    try:
        try:
            path = write(pdf)
        except PdfError as exc:
            print(f"study report: {exc}", file=sys.stderr)
            pdf = False
            path = write(pdf)
    except FileExistsError as exc:
        raise UserError(f"{exc} (study report ... overwrite=true)") from None
    also = ", report.pdf" if pdf else ""
    print(f"report written: {path} (and {path.with_suffix('.html').name}{also}, figures, tables)")
    return path


def _stored_protocol(store, sessions) -> Optional[dict]:
    """The protocol the study's first session stored with its config (blocks, counterbalancing,
    NASA-TLX form), for the report's methods; None when the sessions stored none."""
    if not sessions:
        return None
    protocol = store.session_config(sessions[0].id).get("protocol")
    return protocol if isinstance(protocol, dict) and protocol.get("blocks") else None


def _power_section(out: Path):
    """The blocks of ``study power``'s section when ``out/power`` holds one (else None)."""
    from analysis.power_report import load_section

    return load_section(out / POWER_DIR, prefix=f"{POWER_DIR}/")


def _model_line(path: Path) -> str:
    if not path.exists():
        return "none (no assisted trials driven by a segmenter)"
    meta = path.with_suffix(".json")
    if meta.exists():
        m = json.loads(meta.read_text())
        return (f"{path.name}: preset {m.get('preset', '?')}, method {m.get('method', '?')}, "
                f"trained on {m.get('n_train', '?')} demonstrations (fingerprint "
                f"{str(m.get('fingerprint', '?'))[:12]})")
    return path.name
