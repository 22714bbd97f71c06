"""``study calibrate study=NAME`` on a population recorded by the harness (a real SQLite study,
trials with planted times): the outputs, the progress, the members left out, and bad input as
one line with nothing written."""
from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest


from analysis.calibrate import CALIBRATE_COLUMNS, COMPARISON_COLUMNS

BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
          "{phase:test,condition:placebo,trials:2,tlx:true},"
          "{phase:test,condition:assisted_oracle,trials:2,tlx:true}]")


@pytest.fixture(scope="module")
def population_root(tmp_path_factory):
    """12 complete members (every condition order twice) and a 13th whose session stopped after
    one trial: times 50 + practice + noise, 6 s shorter with assisted_oracle; model NASA-TLX
    forms."""
    from harness_helpers import run_trial

    from study.config import load_protocol
    from study.protocol import make_plan, plan_rng
    from study.storage import StudyStore
    from study.session.model_forms import model_form

    protocol = load_protocol("calibrate", [BLOCKS])
    root = tmp_path_factory.mktemp("population") / "studies"
    rng = np.random.default_rng(0)
    with StudyStore.open(root, "pop") as store:
        for k in range(13):
            code = f"P{k + 1:05d}"
            store.enroll_participant(code, synthetic=True, participant_index=k)
            plan = make_plan(protocol, k, plan_rng(0, k), participant=code, study_seed=0)
            session = store.start_session(code, plan, config={"test": True})
            skill = rng.normal(0, 5)
            while (spec := store.begin_trial(session.id)) is not None:
                t = 50 + skill - 0.5 * spec.seq + rng.normal(0, 3) - (
                    6.0 if spec.condition == "assisted_oracle" else 0.0)
                run_trial(store, spec, time_s=t)
                if k == 12:
                    break
            if k == 12:
                continue
            for b in session.plan["blocks"]:
                model_form(store, session.id, b["block"])
            store.finish_session(session.id)
    return root


def _calibrate(root, cwd, *args):
    from harness_helpers import study_cli

    return study_cli("calibrate", f"storage.root={root}", "study=pop", *args, cwd=cwd)


def test_calibrate_writes_the_tables_figure_and_section(population_root, tmp_path):
    r = _calibrate(population_root, tmp_path, "n=[4,6]", "replicates=200", "pilots=1",
                   "power_replicates=200")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "reports" / "pop" / "calibrate"
    t = pd.read_csv(out / "calibrate.csv")
    assert tuple(t.columns) == CALIBRATE_COLUMNS
    assert set(t.n) == {4, 6} and (t.population == 12).all() and (t.replicates == 200).all()
    assert set(t.contrast) == {"placebo - unassisted", "assisted_oracle - unassisted"}
    c = pd.read_csv(out / "power_comparison.csv")
    assert tuple(c.columns) == COMPARISON_COLUMNS and set(c.contrast) == {
        "assisted_oracle - unassisted"}
    meta = json.loads((out / "calibrate.json").read_text())
    assert meta["left_out"] == ["P00013"] and meta["population"] == 12
    assert meta["group_sizes"] == [2] * 6
    md = (out / "calibrate.md").read_text()
    assert "Calibration of the primary analysis" in md and "](calibrate.png)" in md
    assert "1 participant(s) without a complete session were left out: P00013" in md
    for f in ("calibrate.png", "calibrate.pdf"):
        assert (out / f).stat().st_size > 1000
    assert "calibrate: replicate studies 2/2" in r.stdout          # progress
    assert "population: 12 complete participants (1 not complete, left out)" in r.stdout
    assert "type-I, completion_time_s, mixedlm [participant] (containment_t): n=4 " in r.stdout
    # 12 members in 6 orders hold one disjoint study of 6: no verdict at n = 6
    assert re.search(r"n=6 \d\.\d+ \[\d\.\d+, \d\.\d+\] undecided", r.stdout), r.stdout
    assert set(t.loc[t.within_nominal.notna() & (t.n == 6), "verdict"]) == {"undecided"}
    assert "too small to tell" in md

    again = _calibrate(population_root, tmp_path, "n=[4]", "replicates=50", "pilots=0")
    assert again.returncode == 2 and "overwrite=true" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    assert set(pd.read_csv(out / "calibrate.csv").n) == {4, 6}     # untouched
    replaced = _calibrate(population_root, tmp_path, "n=[4]", "replicates=50", "pilots=0",
                          "overwrite=true", "quiet=true")
    assert replaced.returncode == 0, replaced.stderr
    assert set(pd.read_csv(out / "calibrate.csv").n) == {4}
    assert "replicate studies" not in replaced.stdout


@pytest.mark.parametrize("args, says", [
    (["n=[1]"], "n=[1] is invalid"),
    (["n=[4,20]"], "a counterbalanced study holds at most 12; run more participants or drop n=20"),
    (["n=[4,20,30,40]"], "holds at most 12; run more participants or drop n=20, 30, 40"),
    (["replicates=0"], "replicates=0 is invalid"),
    (["pilot_n=1"], "pilot_n=1 is invalid"),
    (["operator=keyboard"], "operator='keyboard' is invalid: allowed: synthetic"),
    (["participant=0"], "participant=0 is invalid"),
    (["participant=999999", "members_per_job=2"], "members_per_job=2 is invalid"),
    (["study=nosuch"], "study 'nosuch' has no records"),
])
def test_bad_input_is_one_line_and_writes_nothing(population_root, tmp_path, args, says):
    r = _calibrate(population_root, tmp_path, *args)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert says in r.stderr
    assert not (tmp_path / "reports").exists()


def test_a_member_of_a_study_another_job_is_creating_is_new(tmp_path):
    # what a --multirun's first job leaves for the others while it gives the new file its schema
    from study.config import compose, to_object
    from study.verbs.calibrate import member_state

    (tmp_path / "pop").mkdir(mode=0o700)
    (tmp_path / "pop" / "study.sqlite").touch(mode=0o600)
    cfg = to_object(compose("calibrate", [f"storage.root={tmp_path}", "study=pop",
                                          "participant=1"]), "calibrate")
    assert member_state(cfg, "P00001") == "new"
