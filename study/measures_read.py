"""The trials table with every trial's measures as the current definitions give them
(:mod:`study.sim.measures`): a stored row whose metrics lack ``measures_version``
:data:`~study.sim.measures.MEASURES_VERSION` (a trial recorded before them, when orientation
corrections and regrasps were the synthetic operator's own counts and 0 for a person) has its
measures recomputed from its trial file on read. Storage returns what was stored (it does not
import the simulation); ``study report`` and ``study export`` read through here."""
from __future__ import annotations

import json
from pathlib import Path

from contracts.metrics import TRIAL_METRICS


def recomputed_measures(store) -> dict[str, dict]:
    """``trial_file -> metrics`` recomputed from the files of the stored rows with older
    measures (a file that is missing or unreadable keeps its stored metrics)."""
    from study.closed_loop import study_tolerance
    from study.sim.measures import MEASURES_VERSION, trial_measures
    from study.sim.result import read_result

    out: dict[str, dict] = {}
    tolerance = None
    for s in store.sessions():
        for r in store.trials(s.id):
            stored = json.loads(r["metrics_json"] or "{}")
            if not r["trial_file"] or stored.get("measures_version", 1) >= MEASURES_VERSION:
                continue
            path = Path(store.folder) / r["trial_file"]
            if not path.is_file():
                continue
            if tolerance is None:
                tolerance = study_tolerance(store.folder)
            try:
                result = read_result(path, skip=("frames",))
            except Exception:   # a damaged file is study verify's to report; keep the stored
                continue
            out[r["trial_file"]] = trial_measures(result, tolerance).to_dict()
    return out


def trials_table(store):
    """``store.trials_table()`` with the metric columns of older rows recomputed from their
    trial files (an imported study's table is returned as it was imported)."""
    df = store.trials_table()
    if store.imported or not len(df):
        return df
    fresh = recomputed_measures(store)
    if not fresh:
        return df
    df = df.copy()
    rows = df.trial_file.isin(list(fresh))
    for key in TRIAL_METRICS:
        if key not in df.columns:
            continue
        values = [fresh[f].get(key) for f in df.loc[rows, "trial_file"]]
        if TRIAL_METRICS[key] == "count":
            df.loc[rows, key] = [None if v is None else int(v) for v in values]
        else:
            df[key] = df[key].astype("float64")
            df.loc[rows, key] = [float("nan") if v is None else float(v) for v in values]
    return df
