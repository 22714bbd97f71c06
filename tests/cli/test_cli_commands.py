"""Commands as the README says: its quoting works from a real shell, a grammar error says how to
quote, a paused session says how it goes on, the plan shows seeds and overrides, a mistyped key
gets the nearest allowed one, a refused command imports no model or simulator, and ``study fit``
says what it does before the slow start."""
from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest
from harness_helpers import REPO, env, one_line_error, study_cli

from harness_helpers import enroll_and_start, run_session

README = REPO / "README.md"
REASON = "typo; checked against the paper sheet"


def _readme_command(start: str) -> str:
    """The README's command line beginning with ``start``, continuation lines joined."""
    lines = README.read_text().splitlines()
    i = next(i for i, line in enumerate(lines) if line.strip().startswith(start))
    cmd = lines[i].strip()
    while cmd.endswith("\\"):
        i += 1
        cmd = cmd[:-1] + " " + lines[i].strip()
    return cmd


def _bash(command: str, cwd: Path) -> subprocess.CompletedProcess:
    """``command`` through a real shell, ``study`` being this checkout's console script."""
    fn = f"study() {{ {shlex.quote(sys.executable)} -m study.cli \"$@\"; }}; "
    return subprocess.run(["bash", "-c", fn + command], cwd=cwd, env=env(), capture_output=True,
                          text=True, timeout=120)


def _form(mental: int):
    from study.tlx import PAIRS, Pick, TlxForm

    ratings = {"mental": mental, "physical": 20, "temporal": 50, "performance": 30,
               "effort": 60, "frustration": 40}
    return TlxForm(ratings, tuple(Pick(i, a, b, a) for i, (a, b) in enumerate(PAIRS, 1)))


def _person_done(root: Path, study_name: str = "pilot"):
    """A person P01 whose 12 trials are all recorded and no form yet; the session still running
    (as when the form after the last block was interrupted)."""
    from study.storage import StudyStore

    store = StudyStore.open(root, study_name)
    _, session = enroll_and_start(store, "P01", synthetic=False)
    run_session(store, session.id)
    return store, session


# --- 8: the README's quoting, and a grammar error's hint ---------------------------------------

@pytest.fixture
def mismatched(tmp_path):
    """studies/pilot with P01's block 3 entered twice from paper, entry 2 with a typo."""
    store, session = _person_done(tmp_path / "studies")
    store.add_tlx(session.id, 3, _form(55), source="file", entry=1, entered_by="AB")
    store.add_tlx(session.id, 3, _form(70), source="file", entry=2, entered_by="CD")
    yield tmp_path, store, session
    store.close()


def test_the_readmes_correct_command_works_from_a_shell(mismatched):
    cwd, store, session = mismatched
    cmd = _readme_command("study correct study=pilot target=tlx")
    r = _bash(cmd, cwd)
    assert r.returncode == 0, r.stderr
    assert "mental set to 55" in r.stdout and "form status: confirmed" in r.stdout
    log = [a for a in store.audit_log("tlx_forms") if a["field"] == "mental"]
    assert [(a["old_value"], a["new_value"], a["actor"], a["reason"]) for a in log] == [
        (70, 55, "AB", REASON)]


def test_an_unquoted_value_with_a_semicolon_says_how_to_quote_it(mismatched):
    cwd, store, _ = mismatched
    cmd = _readme_command("study correct study=pilot target=tlx").replace(
        f"""'reason="{REASON}"'""", f'reason="{REASON}"')
    assert f'reason="{REASON}"' in cmd and "'reason" not in cmd
    line = one_line_error(_bash(cmd, cwd))
    assert line.startswith("study correct: error: Hydra's override grammar cannot read "
                           f"'reason={REASON}'")
    assert line.endswith(f"""'reason="{REASON}"'""")   # the form to type
    assert "LexerNoViableAltException" not in line
    assert store.audit_log("tlx_forms") == [] or all(
        a["field"] != "mental" for a in store.audit_log("tlx_forms"))


@pytest.mark.parametrize("override", ["reason=a)b", "reason=[a,b", "reason=it's"])
def test_every_grammar_error_is_one_line_with_the_quoting(override):
    line = one_line_error(study_cli("correct", "study=s", override))
    assert f"cannot read {override!r}" in line and "inside the shell's quotes" in line


def test_a_grammar_error_in_a_multirun_or_help_is_the_same_line():
    for extra in (["--multirun"], ["--help"]):
        line = one_line_error(study_cli("correct", "study=s", "reason=a;b", *extra))
        assert "cannot read 'reason=a;b'" in line and """'reason="a;b"'""" in line


# --- 9: a session paused in a form says how it goes on -----------------------------------------

def _session_lines(root: Path) -> list[str]:
    r = study_cli("status", f"storage.root={root}", "study=pilot")
    assert r.returncode == 0, r.stderr
    return r.stdout.splitlines()


def test_status_of_a_session_paused_in_a_form_and_then_entered_from_paper(tmp_path):
    from study.storage import StudyStore

    root = tmp_path / "studies"
    store, session = _person_done(root)
    try:
        st = store.status().participants[0].sessions[0]
        assert st.status == "running" and st.trials_remaining == 0
        assert (st.next_step.kind, st.next_step.block) == ("tlx_form", 3)
        lines = _session_lines(root)
        i = next(i for i, line in enumerate(lines) if "session 1 [running]" in line)
        assert "0 remaining" in lines[i]
        assert any(line.strip().startswith("paused in the NASA-TLX form of block 3: "
                                           "resume=true to take it and finish the session")
                   for line in lines[i:]), lines
        for block in (3, 4):   # the forms typed in from paper later
            store.add_tlx(session.id, block, _form(55), source="file", entry=1,
                          entered_by="AB")
        assert store.status().participants[0].sessions[0].next_step.kind == "finish"
        assert ("      all trials done and all forms entered: resume=true to finish the "
                "session") in _session_lines(root)
        store.finish_session(session.id)
    finally:
        store.close()
    with StudyStore.open(root, "pilot") as store:
        assert store.status().participants[0].sessions[0].next_step is None
    assert not any("resume=true" in line for line in _session_lines(root))


def test_status_of_a_session_stopped_between_trials_and_one_running_now(tmp_path):
    from study.storage import StudyStore

    root = tmp_path / "studies"
    with StudyStore.open(root, "pilot") as store:
        _, session = enroll_and_start(store, "P01", synthetic=False)
        for _ in range(4):   # block 1 and the first trial of block 2
            from harness_helpers import run_trial

            run_trial(store, store.begin_trial(session.id))
    assert ("      stopped before block 2 trial 2: resume=true to continue (8 trial(s) left)"
            in _session_lines(root))
    with StudyStore.open(root, "pilot") as store:
        store.claim_session(session.id)   # this live process owns it, heartbeat fresh
        st = store.status().participants[0].sessions[0]
        assert st.next_step is None and f"pid {os.getpid()}" in st.running_now
        assert any(line.startswith(f"      running now: pid {os.getpid()}")
                   for line in _session_lines(root))
        store.release_session(session.id)


# --- 10: the plan's seeds, pegs and overrides --------------------------------------------------

def test_plan_shows_each_trials_seed_and_what_the_pegs_mean():
    from study.config import load_protocol
    from study.protocol import make_plan, plan_rng

    r = study_cli("plan", "participant_index=1")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "plan for index 1 (protocol seed, order assisted -> unassisted, 12 trials)"
    assert "left peg L to right peg R" in lines[1] and "operator seed" in lines[1]
    plan = make_plan(load_protocol("seed"), 1, plan_rng(0, 1), study_seed=0)
    shown = [tuple(map(int, m.groups())) for m in
             (re.match(r"^    trial \d+ \(#\d+\): pegs (\d+)->(\d+), seed (\d+)$", line)
              for line in lines) if m]
    assert shown == [(t["peg_from"], t["peg_to"], t["seed"])
                     for b in plan["blocks"] for t in b["trials"]]


def test_plan_names_protocol_keys_overridden_on_the_command_line():
    blocks = ("protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
              "{phase:test,condition:assisted,trials:2}]")
    r = study_cli("plan", blocks)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0] == ("plan for index 0 (protocol seed, blocks overridden on "
                                        "the command line, order unassisted -> assisted, "
                                        "4 trials)")
    r = study_cli("plan", "protocol=validity")   # a protocol file as it is: nothing overridden
    assert r.returncode == 0 and "overridden" not in r.stdout.splitlines()[0]
    r = study_cli("plan", "protocol.rest_between_blocks_s=30")
    assert "rest_between_blocks_s overridden on the command line" in r.stdout.splitlines()[0]


# --- 11: a name for a participant, a mistyped key ----------------------------------------------

def test_a_name_as_participant_gets_the_pseudonym_message():
    line = one_line_error(study_cli("run", "study=s", "participant=John"))
    assert "participant='John' is not a valid pseudonymous ID" in line and "P01" in line
    line = one_line_error(study_cli("plan", "participant=John"))
    assert "unknown config key 'participant' (did you mean 'participant_index'?)" in line


@pytest.mark.parametrize("args, near", [
    (["run", "study=s", "participant=P01", "particpant_index=0"], "participant_index"),
    (["correct", "study=s", "reson=x"], "reason"),
    (["run", "study=s", "participant=P01", "protocol.blokcs=[]"], "protocol.blocks"),
])
def test_an_unknown_key_suggests_the_nearest_allowed_one(args, near):
    assert f"(did you mean {near!r}?)" in one_line_error(study_cli(*args))


def test_a_key_like_no_allowed_one_gets_no_suggestion():
    assert "did you mean" not in one_line_error(study_cli("status", "study=s", "zzzz=1"))


# --- 12: refused commands import no model or simulator -----------------------------------------

HEAVY = ("torch", "mujoco", "pandas", "pygame", "matplotlib", "scipy")
_PROBE = """
import json, sys
from study.cli import main
try:
    main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
print(json.dumps([code, [m for m in {heavy!r} if m in sys.modules]]), file=sys.stderr)
"""


def _no_display_env() -> dict:
    e = env()
    for k in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        e.pop(k, None)
    return e


@pytest.mark.parametrize("args, says", [
    (["run", "study=s", "participant=John"], "pseudonymous ID"),
    (["run", "study=s", "participant=P01", "operator=keyboard"], "needs a screen"),
    (["run", "study=s", "participant=P01"], "no segmenter model"),
    (["demos", "n=-1"], "n=-1"),
    (["trial", "seed=x"], "seed=x"),
    (["fit", "study=s", "demos=no-such-folder"], "does not exist"),
    (["evaluate", "study=s", "demos=no-such-folder"], "does not exist"),
    (["correct", "study=s", "reason=a;b"], "quotes"),
])
def test_a_refused_command_imports_no_model_or_simulator(tmp_path, args, says):
    r = subprocess.run([sys.executable, "-c", _PROBE.format(heavy=HEAVY), *args],
                       cwd=tmp_path, env=_no_display_env(), capture_output=True, text=True,
                       timeout=120)
    *lines, last = r.stderr.strip().splitlines()
    code, heavy = json.loads(last)
    assert code == 2 and len(lines) == 1 and says in lines[0], r.stderr
    assert heavy == [], (args, heavy)


def test_bench_startup_covers_the_error_paths():
    from study.bench import startup

    labels = set(startup.error_cases(Path("root")))
    assert {"study run participant=John", "study demos n=-1", "study trial seed=x",
            "study run operator=keyboard (no display)"} <= labels


# --- 13: study fit's first line comes before the slow start ------------------------------------

def test_fit_says_what_it_loads_before_the_slow_start_also_into_a_pipe(tmp_path):
    demos = tmp_path / "demos"
    demos.mkdir()
    for k in range(3):   # not readable trial files: the fit fails, but only after its start
        (demos / f"d{k}.trial.zip").write_bytes(b"not a zip")
    proc = subprocess.Popen([sys.executable, "-m", "study.cli", "fit", "study=s",
                             f"demos={demos}", f"storage.root={tmp_path / 'studies'}"],
                            cwd=tmp_path, env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        first = proc.stdout.readline()
        still_working = proc.poll() is None
        assert first == f"fit: loading 3 demonstration file(s) from {demos} (then torch and " \
                        "the segmenter start) ...\n"
        assert time.monotonic() - t0 < 60
        assert still_working   # torch and the files come after the line
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2 and "Traceback" not in err, err
