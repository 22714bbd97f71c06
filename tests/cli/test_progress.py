"""Progress of long work (study.progress): rich bars on a terminal, plain lines at most every few
seconds otherwise, nothing with quiet; and ``study demos`` / ``study fit`` as a user runs them
with their output piped."""
from __future__ import annotations

import io
import os
import re
import subprocess
import sys

from harness_helpers import study_cli
from rich.console import Console

from study.progress import ENV_EVERY_S, Reporter


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _epochs(rep: Reporter, clock: Clock, n: int = 8, step_s: float = 10.0) -> None:
    """What the segmenter's backbone loop reports: k = 0, then k after each epoch."""
    progress = rep.callback()
    progress("backbone epoch", 0, n)
    for k in range(1, n + 1):
        clock.t += step_s
        progress("backbone epoch", k, n)


def _plain_text(s: str) -> str:
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", s)


def test_plain_lines_are_throttled_with_one_at_the_end():
    out, clock = io.StringIO(), Clock()
    with Reporter("fit", out=out, clock=clock, every_s=25) as rep:
        _epochs(rep, clock)
    assert out.getvalue().splitlines() == [
        "fit: backbone epoch 3/8, elapsed 30 s, ETA 50 s",
        "fit: backbone epoch 6/8, elapsed 60 s, ETA 20 s",
        "fit: backbone epoch 8/8, done in 80 s",
    ]


def test_each_run_of_a_stage_is_a_stage_and_an_unfinished_one_says_so():
    out, clock = io.StringIO(), Clock()
    with Reporter("evaluate", out=out, clock=clock, every_s=1000) as rep:
        progress = rep.callback()
        for _ in range(2):  # e.g. the feature frames of two pipelines
            progress("feature frames", 0, 128)
            clock.t += 2
            progress("feature frames", 64, 128)
            clock.t += 2
            progress("feature frames", 128, 128)
        progress("split", 0, 1)
        clock.t += 5
        progress("split", 0, 0)  # a stage without steps is ignored
    assert out.getvalue().splitlines() == [
        "evaluate: feature frames 128/128, done in 4 s",
        "evaluate: feature frames 128/128, done in 4 s",
        "evaluate: split 0/1, stopped after 5 s",
    ]


def test_an_error_closes_the_stages_without_their_lines():
    out, clock = io.StringIO(), Clock()
    try:
        with Reporter("fit", out=out, clock=clock) as rep:
            rep.callback()("backbone epoch", 0, 8)
            raise ValueError("bad data")
    except ValueError:
        pass
    assert out.getvalue() == ""


def test_a_verbs_own_step_lines_carry_elapsed_and_time_left():
    out, clock = io.StringIO(), Clock()
    with Reporter("demos", out=out, clock=clock, every_s=0) as rep:
        with rep.stage("demonstrations", 3, log=False) as stage:
            assert stage.status() == "elapsed 0 s"
            for name in ("demo_000", "demo_001", "demo_002"):
                clock.t += 40
                stage.advance()
                rep.say(f"  [{stage.k}/{stage.total}] {name}; {stage.status()}")
    assert out.getvalue().splitlines() == [
        "  [1/3] demo_000; elapsed 40 s, about 80 s left",
        "  [2/3] demo_001; elapsed 80 s, about 40 s left",
        "  [3/3] demo_002; elapsed 120 s",
    ]


def test_quiet_reports_nothing():
    out, clock = io.StringIO(), Clock()
    with Reporter("fit", quiet=True, out=out, clock=clock, every_s=0) as rep:
        assert rep.callback() is None  # the segmenter's loops report to no one
        with rep.stage("demonstrations", 2) as stage:
            stage.advance()
            rep.say("  [1/2] demo_000")
            stage.advance()
    assert out.getvalue() == ""


def test_terminal_shows_bars_and_keeps_one_line_per_stage():
    buf, clock = io.StringIO(), Clock()
    console = Console(force_terminal=True, file=buf, width=120, color_system=None)
    with Reporter("fit", console=console, clock=clock, every_s=0) as rep:
        assert rep.mode == "terminal"
        _epochs(rep, clock)
    text = _plain_text(buf.getvalue())
    screens = [s for s in re.split(r"[\r\n]", text) if s.strip()]
    bar = [s for s in screens if "fit: backbone epoch" in s and "elapsed" in s and "/8" in s]
    assert any(" 3/8 " in s and "0:00:30" in s and "left 0:00:50" in s for s in bar), bar
    assert any(" 0/8 " in s and "left -:--:--" in s for s in bar), bar
    assert "━" in text
    # the bars are erased when the stage ends; its line stays
    assert screens[-1] == "fit: backbone epoch 8/8, done in 80 s"
    assert "ETA" not in text  # no plain lines on a terminal


def test_not_a_terminal_means_plain_lines():
    buf, clock = io.StringIO(), Clock()
    console = Console(file=buf, width=120)  # a StringIO is no terminal
    with Reporter("fit", console=console, clock=clock, every_s=0) as rep:
        assert rep.mode == "plain"
        _epochs(rep, clock, n=2)
    assert buf.getvalue().splitlines() == ["fit: backbone epoch 1/2, elapsed 10 s, ETA 10 s",
                                           "fit: backbone epoch 2/2, done in 20 s"]


# -- the verbs, as a user runs them, output piped ------------------------------------------------

STUDY = [sys.executable, "-m", "study.cli"]
FRAMES = ["apparatus.frames.width=64", "apparatus.frames.height=64", "apparatus.frames.hz=4"]
TINY = ["segmenter.visual.image_size=32", "segmenter.visual.epochs=2",
        "segmenter.visual.frames_per_epoch=100", "segmenter.autoencoder.epochs=3",
        "segmenter.clustering.visual_k_max=4", "segmenter.clustering.kinematic_k_max=3",
        "threads=1"]
LINE = r"elapsed \d+ s, ETA \d+ s"


def _run(args, cwd):
    env = dict(os.environ, MUJOCO_GL="egl", OMP_NUM_THREADS="1", **{ENV_EVERY_S: "0"})
    r = subprocess.run(STUDY + args, cwd=cwd, capture_output=True, text=True, env=env,
                       timeout=600)
    assert r.returncode == 0, (args, r.stdout[-2000:], r.stderr[-2000:])
    return r.stdout


def _ok(r) -> str:
    assert r.returncode == 0, (r.args, r.stdout[-2000:], r.stderr[-2000:])
    return r.stdout


def test_demos_and_fit_show_progress_in_a_pipe_and_quiet_removes_it(tmp_path):
    out = _run(["demos", "n=2", "out=d", *FRAMES], tmp_path)
    assert re.search(r"^  \[1/2\] demo_000: success in [\d.]+ s \(.*\); "
                     r"elapsed \d+ s, about \d+ s left$", out, re.M), out
    assert re.search(r"^  \[2/2\] demo_001: .*; elapsed \d+ s$", out, re.M), out
    # quiet=true, here through the console script's main in this process (output not a terminal)
    quiet = _ok(study_cli("demos", "n=1", "out=q", "quiet=true", *FRAMES, cwd=tmp_path))
    assert "[1/1]" not in quiet and "elapsed" not in quiet
    assert quiet.startswith("recording 1 demonstrations") and "done: 1/1 succeeded" in quiet

    out = _run(["fit", "study=p", "demos=d", *TINY], tmp_path)
    lines = out.splitlines()
    assert lines[0] == ("fit: loading 2 demonstration file(s) from d (then torch and the "
                        "segmenter start) ...")   # before torch is imported
    assert lines[1].startswith("fitting hierarchical") and lines[-1].startswith("saved ")
    for stage, n in (("backbone epoch", 2), ("autoencoder epoch", 3)):
        assert f"fit: {stage} 1/{n}, " in out and re.search(
            rf"^fit: {stage} 1/{n}, {LINE}$", out, re.M), out
        assert re.search(rf"^fit: {stage} {n}/{n}, done in \d+ s$", out, re.M), out
    assert re.search(rf"^fit: feature frames 64/(\d+), {LINE}$", out, re.M), out
    assert re.search(r"^fit: visual k candidate (\d+)/\1, done in \d+ s$", out, re.M), out
    assert not [s for s in lines if "\x1b" in s or "━" in s]  # no terminal codes in a pipe

    quiet = _ok(study_cli("fit", "study=p", "demos=d", "overwrite=true", "quiet=true", *TINY,
                          cwd=tmp_path))
    assert [s.split(" ")[0] for s in quiet.splitlines()] == ["fit:", "fitting", "saved"], quiet
