"""`study demos` and `study trial` as a user runs them, through the console script's main in this
process (its exit status, output and files), real simulator, real files; and two workers started
after the caller has rendered, in a process of its own."""
import json

import numpy as np
from harness_helpers import study_cli

from study.trialfile import read_trial

SMALL = ["apparatus.frames.width=64", "apparatus.frames.height=64", "apparatus.frames.hz=4"]


def _run(args, cwd):
    return study_cli(*args, cwd=cwd)


def test_demos_records_a_dataset_and_never_overwrites(tmp_path):
    r = _run(["demos", "n=2", "out=d", "workers=2", *SMALL], tmp_path)
    assert r.returncode == 0, r.stderr
    files = sorted((tmp_path / "d").glob("*.trial.zip"))
    assert [f.name for f in files] == ["demo_000.trial.zip", "demo_001.trial.zip"]
    index = json.loads((tmp_path / "d" / "dataset.json").read_text())
    assert index["n"] == 2
    drops = [d["drops"] for d in index["demonstrations"]]
    assert drops == [read_trial(f, skip=("frames",)).manifest["drops"] for f in files]
    assert ("none of the 2 successful demonstrations has a drop" in r.stdout) == (sum(drops) == 0)
    pegs = set()
    for f in files:
        rec = read_trial(f)
        m, a = rec.manifest, rec.arrays
        assert m["outcome"]["kind"] == "success"
        assert m["vocabulary"]["segments"][0] == "reach_left"
        assert a["frames"].shape[1:] == (64, 64, 3) and a["frames"].dtype == np.uint8
        assert len(a["frames"]) == len(a["frame_t"]) == len(a["frame_labels"])
        assert np.all(np.diff(a["frame_t"]) > 0)
        pegs.add((m["pegs"]["origin"], m["pegs"]["target"]))
    assert len(pegs) == 2  # different peg pairs
    before = {f.name: f.read_bytes() for f in files}
    again = _run(["demos", "n=2", "out=d", *SMALL], tmp_path)
    assert again.returncode == 2
    assert again.stderr.count("\n") == 1 and "never overwritten" in again.stderr
    assert {f.name: f.read_bytes() for f in files} == before
    # no Hydra output folders in the user's directory
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


def test_bad_config_is_one_clear_line(tmp_path):
    cases = {
        ("demos", "bogus=1"): "unknown config key 'bogus'",
        ("demos", "n=-1"): "n=-1 is invalid",
        ("demos", "apparatus.frames.width=0"): "apparatus.frames.width=0",
        ("demos", "apparatus.frames.hz=-5"): "apparatus.frames.hz=-5.0 is invalid",
        ("trial", "origin=7"): "origin=7 is invalid: must be a left peg index 0..2",
        ("trial", "assistance=sometimes"): "no config 'assistance/sometimes'",
        ("trial", "assistance.mode=maybe"): "assistance.mode='maybe' is invalid",
    }
    for args, expected in cases.items():
        r = _run(list(args), tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        assert expected in r.stderr, (args, r.stderr)
        assert r.stderr.strip().count("\n") == 0, r.stderr
        assert "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []  # nothing ran, nothing written


def test_help_lists_verbs_and_config(tmp_path):
    r = _run(["--help"], tmp_path)
    assert r.returncode == 0 and "demos" in r.stdout and "trial" in r.stdout
    r = _run(["demos", "--help"], tmp_path)
    assert r.returncode == 0 and "skill_spread" in r.stdout and "apparatus" in r.stdout


def test_trial_verb_writes_an_oracle_trial(tmp_path):
    r = _run(["trial", "origin=2", "target=1", "seed=3", "assistance=oracle", "out=t",
              "apparatus.frames.enabled=false"], tmp_path)
    assert r.returncode == 0, r.stderr
    (f,) = (tmp_path / "t").glob("*.trial.zip")
    m = read_trial(f).manifest
    assert m["outcome"]["kind"] == "success" and m["assistance"]["source"] == "oracle"
    assert "completion time" in r.stdout


def test_demos_says_how_many_demonstrations_include_a_drop():
    from study.verbs.demos import drop_coverage

    ok, failed = {"kind": "success"}, {"kind": "failed"}
    assert drop_coverage([{"outcome": ok, "drops": 0}, {"outcome": failed, "drops": 2}]) == (
        "none of the 1 successful demonstrations has a drop: a segmenter fit on them has never "
        "seen a dropped tube or a re-grasp")
    assert drop_coverage([{"outcome": ok, "drops": 1}, {"outcome": ok, "drops": 0}]) == (
        "1 of the 2 successful demonstrations include a drop")


def test_two_workers_start_after_the_caller_has_rendered(tmp_path):
    # a caller that has rendered holds a GL driver's threads; a worker forked from it hung
    # (timeout) before the pool's workers came from a fork server (study/worker_pool.py)
    import subprocess
    import sys

    from harness_helpers import env

    script = ("from study.sim.apparatus import Apparatus\n"
              "from study.sim.config import ApparatusConfig\n"
              "Apparatus(ApparatusConfig()).render(64, 64)\n"
              "from study.cli import main\n"
              "main(['demos', 'n=2', 'workers=2', 'out=d', " + ", ".join(
                  repr(a) for a in SMALL) + "])\n")
    r = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env(),
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "done: 2/2 succeeded" in r.stdout
