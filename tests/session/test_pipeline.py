"""The whole pipeline as the main job runs it, on tiny settings: demos -> fit -> evaluate ->
an assisted session driven by the online segmenter -> report, each verb through the console
script's ``main`` in this process (as ``study main`` runs them; the processes themselves are
tested in tests/cli and tests/session/test_run_session.py)."""
import contextlib
import io
import json

import pandas as pd
import pytest
from harness_helpers import study_cli

from study.demodata import load_demonstrations
from study.storage import StudyStore
from study.trialfile import read_trial

FRAMES = ["apparatus.frames.width=64", "apparatus.frames.height=64", "apparatus.frames.hz=4"]
TINY = ["segmenter.visual.image_size=32", "segmenter.visual.epochs=1",
        "segmenter.visual.frames_per_epoch=100", "segmenter.autoencoder.epochs=4",
        "segmenter.clustering.visual_k_max=4", "segmenter.clustering.kinematic_k_max=3"]


def _run(args, cwd):
    r = study_cli(*args, cwd=cwd)
    assert r.returncode == 0, (args, r.stdout[-2000:], r.stderr[-2000:])
    return r


@pytest.mark.slow
def test_demos_fit_evaluate_run_report(tmp_path):
    _run(["demos", "n=3", "out=demos", "workers=2", *FRAMES], tmp_path)
    # each demonstration's recording conditions, which every split must cover
    plans = json.loads((tmp_path / "demos" / "dataset.json").read_text())["plans"]
    loaded, _, _ = load_demonstrations(tmp_path / "demos", frames=False)
    by_name = {p["name"]: p for p in plans}
    for d in loaded:
        assert {k: d.conditions[k] for k in ("origin", "target")} == {
            k: by_name[d.name][k] for k in ("origin", "target")}
        assert isinstance(d.conditions["had_drop"], bool)
    bad = study_cli("evaluate", "study=p", "demos=demos", "segmenter.evaluation.n_test=1",
                    "segmenter.evaluation.stratify_by=[operator]", *TINY, cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    assert "stratify_by names 'operator'" in bad.stderr and "origin" in bad.stderr
    assert not (tmp_path / "studies" / "p").exists() or not any(
        (tmp_path / "studies" / "p").rglob("table1.csv"))
    _run(["fit", "study=p", "demos=demos", *TINY], tmp_path)
    model = tmp_path / "studies" / "p" / "segmenter.pt"
    assert model.exists()
    summary = json.loads(model.with_suffix(".json").read_text())
    assert summary["n_train"] == 3 and summary["visual_k"] >= 1
    evaluate = ["evaluate", "study=p", "demos=demos", "segmenter.evaluation.n_test=1",
                "segmenter.evaluation.min_train=2", "segmenter.evaluation.latency_frames=30",
                "segmenter.evaluation.methods=[gripper_rule]", "deploy=true", *TINY]
    r = study_cli(*evaluate, cwd=tmp_path)
    assert r.returncode == 2 and "overwrite=true" in r.stderr  # never replaces a model silently
    _run(evaluate + ["overwrite=true"], tmp_path)
    ev = tmp_path / "studies" / "p" / "evaluation"
    t1 = pd.read_csv(ev / "table1.csv")
    assert {"hierarchical", "gripper_rule"} <= set(t1.method)  # the seed's method always scored
    assert t1.accuracy_mean.between(0, 1).all()
    lat = pd.read_csv(ev / "latency.csv")
    assert len(lat)
    # the deployed model is the one Table I scored: trained on the training split only
    deployed = json.loads(model.with_suffix(".json").read_text())
    test_names = json.loads((ev / "summary.json").read_text())["test_demonstrations"]
    assert deployed["n_train"] == 2 and "deployed_from" in deployed
    assert not set(deployed["training_demonstrations"]) & set(test_names)
    # the README's cross-validation benchmark on the same recordings
    from study.bench import segmenter_cv

    cv_out = io.StringIO()
    with contextlib.chdir(tmp_path), contextlib.redirect_stdout(cv_out):
        code = segmenter_cv.main([
            "demos", "--folds", "3", "--gmm-seeds", "0", "1", "--methods", "hierarchical",
            "gripper_rule", "--threads", "1", "--out", "cv.csv", "--decoders", "",
            "min_duration_fraction=0.5", "--set", *[t.removeprefix("segmenter.") for t in TINY]])
    assert code == 0
    rows = pd.read_csv(tmp_path / "cv.csv")
    assert len(rows) == 3 * 2 * 2 * 2 and set(rows.fold) == {0, 1, 2}  # folds x methods x
    assert set(rows.decoder) == {"preset", "min_duration_fraction=0.5"}  # seeds x decoders
    assert rows.accuracy_mean.between(0, 1).all() and (rows.n_test == 1).all()
    assert (rows.early_activations >= 0).all() and (rows.false_activations >= 0).all()
    assert "open-loop activations" in cv_out.getvalue()
    assert "hierarchical" in cv_out.getvalue() and "overall" in cv_out.getvalue()
    blocks = ("protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true},"
              "{phase:test,condition:assisted,trials:1,tlx:true}]")
    _run(["run", "study=p", "participant=P01", blocks, *FRAMES], tmp_path)
    with StudyStore.open(tmp_path / "studies", "p", create=False) as store:
        trials = store.trials_table()
    assisted = trials[trials.condition == "assisted"]
    assert len(assisted) == 1
    rec = read_trial(tmp_path / "studies" / "p" / assisted.trial_file.iloc[0])
    a = rec.arrays
    read = a["frame_predicted"] >= 0
    assert read.all() and len(read) > 20          # the segmenter read every frame
    assert (a["seg_timings"][read] > 0).all(axis=0)[0]   # feature extraction was timed
    assert a["assist_active"].any()               # its predictions drove the assistance
    _run(["report", "study=p"], tmp_path)
    report = (tmp_path / "reports" / "p" / "report.md").read_text()
    assert "Closed loop" in report and "Completion time" in report
    closed = pd.read_csv(tmp_path / "reports" / "p" / "data" / "closed_loop_per_trial.csv")
    assert {"early_activations", "false_activations", "missed_activations"} <= set(closed)
    assert (tmp_path / "reports" / "p" / "report.html").stat().st_size > 10_000
