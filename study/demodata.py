"""Reading recorded trials into the segmenter's arrays.

The segmenter never imports :mod:`study`; these functions read trial files (demonstrations or a
study's live trials) and hand it :class:`segmenter.Demonstration` arrays plus the segment names
from the files' own vocabulary.
"""
from __future__ import annotations

from pathlib import Path

from study.errors import UserError
from study.trialfile import SUFFIX, TrialFileError, read_trial


def trial_files(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        raise UserError(f"demonstrations folder {str(folder)!r} does not exist; record one with "
                        f"'study demos out={folder}'")
    files = sorted(folder.glob(f"*{SUFFIX}"))
    if not files:
        raise UserError(f"no trial files (*{SUFFIX}) in {str(folder)!r}; record some with "
                        f"'study demos out={folder}'")
    return files


def recording_conditions(manifest: dict) -> dict:
    """What a train/test split must cover (``segmenter.evaluation.stratify_by``): the trial's
    origin and target peg and whether the tube was dropped, from its manifest."""
    out = {}
    pegs = manifest.get("pegs") or {}
    for key in ("origin", "target"):
        if key in pegs:
            out[key] = int(pegs[key])
    if "drops" in manifest:
        out["had_drop"] = bool(manifest["drops"] > 0)
    return out


def load_demonstrations(folder: str | Path, *, frames: bool = True):
    """(demonstrations, segment names) from every trial file in ``folder``, in name order.

    Only successful trials are used (a failed demonstration has no complete segment sequence);
    all files must share one vocabulary.
    """
    from segmenter import Demonstration

    demos, names, skipped = [], None, []
    for path in trial_files(folder):
        try:
            rec = read_trial(path, skip=() if frames else ("frames",))
        except TrialFileError as exc:
            raise UserError(str(exc)) from None
        m = rec.manifest
        if m["outcome"]["kind"] != "success":
            skipped.append(path.name)
            continue
        segs = list(m["vocabulary"]["segments"])
        if names is None:
            names = segs
        elif segs != names:
            raise UserError(f"{path.name} has another label vocabulary than the first file")
        a = rec.arrays
        if frames and "frames" not in a:
            raise UserError(f"{path.name} has no frames (recorded with apparatus.frames."
                            f"enabled=false); the segmenter's visual features need them")
        demos.append(Demonstration(name=path.name[: -len(SUFFIX)],
                                   frames=a.get("frames") if frames else None,
                                   kinematics=a["frame_kinematics"], labels=a["frame_labels"],
                                   t=a["frame_t"], conditions=recording_conditions(m)))
    if not demos:
        raise UserError(f"no successful demonstrations in {str(folder)!r}")
    return demos, names, skipped
