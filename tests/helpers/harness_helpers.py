"""Helpers shared by the harness tests and the worker scripts they start as subprocesses."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

PERSON_META = {"age_band": "18-24", "handedness": "right", "surgical_experience": "none",
               "teleoperation_experience": "none"}


def env(**extra: str) -> dict:
    """The environment of a ``study`` subprocess: this one's, the repository and these helpers
    on the path, and ``extra``."""
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), str(HERE), e.get("PYTHONPATH", "")])
    e.update(extra)
    return e


def one_line_error(r: subprocess.CompletedProcess) -> str:
    """The single stderr line of a user error (exit status 2, no traceback)."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


def study_process(*args: str, cwd=None, input: str | None = None, timeout: float = 120,
                  kill_at: str | None = None, environ: dict | None = None
                  ) -> subprocess.CompletedProcess:
    """``study VERB ...`` as a real subprocess, for tests whose subject is the process: its
    exit by a signal (``kill_at``: ``STUDY_KILL_AT``, a kill point of ``study.faults``), its
    pipes or terminal, its start-up, its environment (``environ``, default :func:`env`), its
    owner-only files under the console script's umask."""
    e = dict(environ) if environ is not None else env()
    e.pop("STUDY_KILL_AT", None)
    if kill_at:
        e["STUDY_KILL_AT"] = kill_at
    return subprocess.run([sys.executable, "-m", "study.cli", *args], cwd=cwd or REPO, env=e,
                          input=input, capture_output=True, text=True, timeout=timeout)


def study_popen(*args: str, cwd=None, **kw) -> subprocess.Popen:
    """``study VERB ...`` started as a real subprocess, its stdout and stderr one text pipe."""
    return subprocess.Popen([sys.executable, "-m", "study.cli", *args], cwd=cwd or REPO,
                            env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **kw)


def study_cli(*args: str, cwd=None, input: str | None = None) -> subprocess.CompletedProcess:
    """``study VERB ...`` run as the console script runs it (``study.cli.main``: the same
    parsing, composition, checks, Hydra app and one-line errors) but in this process, with its
    exit status, stdout and stderr captured and ``input`` as its stdin. A second of start-up
    saved per call; what only a real process shows is :func:`study_process`'s job. The
    process-wide state the console script sets (umask, working folder, ``sys.argv``, SIGINT
    handler, logging, Hydra's global state) is put back afterwards."""
    import contextlib
    import io
    import logging
    import signal
    import traceback

    from hydra.core.global_hydra import GlobalHydra

    from study.cli import main

    out, err = io.StringIO(), io.StringIO()
    root = logging.getLogger()
    saved = (os.umask(0o022), list(sys.argv), signal.getsignal(signal.SIGINT), sys.stdin,
             list(root.handlers), root.level)
    os.umask(saved[0])
    code = 0
    try:
        sys.stdin = io.StringIO(input or "")
        with contextlib.chdir(cwd or REPO), contextlib.redirect_stdout(out), \
                contextlib.redirect_stderr(err):
            try:
                main(list(args))
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except BaseException:  # what the interpreter would print before exiting with 1
                traceback.print_exc()
                code = 1
    finally:
        os.umask(saved[0])
        sys.argv[:] = saved[1]
        signal.signal(signal.SIGINT, saved[2])
        sys.stdin = saved[3]
        root.handlers[:] = saved[4]
        root.setLevel(saved[5])
        GlobalHydra.instance().clear()
    return subprocess.CompletedProcess(["study", *args], code, out.getvalue(), err.getvalue())


def seed_protocol():
    from study.config import load_protocol

    return load_protocol("seed")


def make_record(spec, n: int = 50, frames: int = 0):
    """A small valid trial record for a planned attempt (no simulator needed)."""
    from contracts.labels import vocabulary
    from study.trialfile import TrialRecord

    rng = np.random.default_rng(spec.seed)
    arrays = {
        "t": np.arange(n) / 50.0, "kinematics": rng.normal(size=(n, 14)),
        "labels": np.zeros(n, np.int16), "rcm_error": np.abs(rng.normal(size=n)) * 1e-3,
        "tip_error": np.zeros(n), "assist_active": np.zeros(n, np.int8),
        "predicted": -np.ones(n, np.int16), "frame_t": np.arange(frames) / 10.0,
        "frame_labels": np.zeros(frames, np.int16),
        "frame_kinematics": np.zeros((frames, 14)), "event_t": np.zeros(0),
        "event_code": np.zeros(0, np.int16), "seg_timings": np.zeros((frames, 4)),
        "frame_predicted": -np.ones(frames, np.int16),
    }
    if frames:
        arrays["frames"] = rng.integers(0, 255, size=(frames, 64, 64, 3), dtype=np.uint8)
    manifest = {"trial_id": spec.label(), "seed": spec.seed,
                "pegs": [spec.peg_from, spec.peg_to], "condition": spec.condition,
                "vocabulary": vocabulary()}
    return TrialRecord(manifest=manifest, arrays=arrays)


def enroll_and_start(store, code: str, *, synthetic: bool = True, study_seed: int = 0,
                     index: int | None = None):
    from study.protocol import make_plan, plan_rng

    proto = seed_protocol()
    p = store.get_participant(code)
    if p is None:
        p = store.enroll_participant(
            code, synthetic=synthetic, fields=proto.participant_fields,
            metadata={} if synthetic else PERSON_META,
            consent=None if synthetic else "command_line", participant_index=index)
    plan = make_plan(proto, p.index, plan_rng(study_seed, p.index), participant=code,
                     study_seed=study_seed)
    return p, store.start_session(code, plan, config={"test": True})


def run_trial(store, spec, *, frames: int = 0, time_s: float | None = None):
    from contracts.outcomes import SUCCESS
    from study.trialfile import write_trial

    write_trial(spec.file_path, make_record(spec, frames=frames))
    return store.commit_trial(spec, SUCCESS, completion_time_s=time_s or 40.0 + spec.seq,
                              trial_file=spec.file_path,
                              metrics={"orientation_corrections": spec.seq % 4, "drops": 0,
                                       "regrasps": spec.seq % 2})


def run_session(store, session_id: int, *, frames: int = 0, on_commit=None) -> int:
    n = 0
    while (spec := store.begin_trial(session_id)) is not None:
        run_trial(store, spec, frames=frames)
        n += 1
        if on_commit:
            on_commit(spec)
    return n


def check_consistent(store) -> None:
    """Integrity, one final record per planned trial at most, files present with their sums."""
    from study.trialfile import file_sha256

    assert store.integrity_check() == "ok"
    assert store.conn.execute("PRAGMA foreign_key_check").fetchall() == []
    for s in store.sessions():
        rows = store.trials(s.id)
        keys = [(r["block"], r["trial"], r["attempt"]) for r in rows]
        assert len(keys) == len(set(keys))
        finals = [(r["block"], r["trial"]) for r in rows if r["outcome"] != "aborted"]
        assert len(finals) == len(set(finals))
        for r in rows:
            if r["trial_file"]:
                path = store.folder / r["trial_file"]
                assert path.is_file(), path
                assert file_sha256(path) == r["file_sha256"]


def fake_result(episode, outcome=None, *, completion_time_s: float | None = 40.0, n: int = 40,
                corrections: int = 2):
    """A trial's result as the simulator returns one, made without the simulator: ``n`` control
    steps of plausible arrays walking through the first segments, for the episode the session
    runner asked for (``study.session.trials.TrialToPlay.episode``)."""
    from contracts.outcomes import SUCCESS
    from study.sim.result import TrialResult

    outcome = outcome or SUCCESS
    rng = np.random.default_rng(episode.seed)
    labels = np.minimum(np.arange(n) * 4 // max(n, 1), 3).astype(np.int16)
    arrays = {
        "t": np.arange(n) / 50.0, "kinematics": rng.normal(size=(n, 14)), "labels": labels,
        "rcm_error": np.abs(rng.normal(size=n)) * 1e-4, "tip_error": np.zeros(n),
        "assist_active": np.zeros(n, np.int8), "predicted": labels.copy(),
        "frame_t": np.zeros(0), "frame_labels": np.zeros(0, np.int16),
        "frame_kinematics": np.zeros((0, 14)), "event_t": np.zeros(0),
        "event_code": np.zeros(0, np.int16), "seg_timings": np.zeros((0, 4)),
        "frame_predicted": np.zeros(0, np.int16),
    }
    success = outcome.kind == "success"
    return TrialResult(
        trial_id=episode.trial_id, seed=episode.seed, condition=episode.condition,
        trial_index=episode.trial_index, origin=episode.origin, target=episode.target,
        origin_xy=(0.0, 0.0), target_xy=(0.1, 0.0), outcome=outcome,
        completion_time_s=completion_time_s if success else None,
        t_first_motion_s=0.1, duration_s=n / 50.0, wall_time_s=0.01, realtime_factor=None,
        paced_realtime=False, below_realtime_stretches_s=[], rcm_error_max_m=1e-4,
        tip_error_max_m=0.0, drops=0, grasp_attempts=1, grasp_failures=0, grasp_log=[],
        operator_stats={"orientation_corrections": corrections}, assistance={"mode": "none"},
        segment_transitions=[], kinematics_hz=50.0, frames_hz=None, physics_hz=500.0,
        frame_size=None, software={"test": "fake_result"}, extra=dict(episode.extra),
        arrays=arrays)


def scripted_answers(answers):
    """``ask(prompt) -> str`` for the session runner, answering from ``answers`` in turn: an entry
    ``KeyboardInterrupt`` is Ctrl-C, and the end of the list is the end of input (EOFError)."""
    it = iter(answers)

    def ask(prompt=""):
        a = next(it, None)
        if a is None:
            raise EOFError
        if a is KeyboardInterrupt:
            raise KeyboardInterrupt
        return a

    return ask


def form_answers(participant_index: int, block: int, study_seed: int = 0) -> list[str]:
    """The answers of a whole default NASA-TLX form at the prompt: every rating 50, the first
    member of every pair shown, then y to save."""
    from study.tlx import presentation, presentation_rng

    shown = presentation(presentation_rng(study_seed, participant_index, block))
    return ["50"] * 6 + ["1"] * len(shown) + ["y"]

