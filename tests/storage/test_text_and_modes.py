"""Hardening of what the harness writes and shows: text a user can trust (formulas quoted in every
CSV cell and header, control characters refused on the way in and escaped on the way out, free
text with a length limit), everything written readable by its owner only, staging that a killed
run left behind removed by the next run and never taken for output, and every config number
finite and within its range before anything is recorded. Real command-line subprocesses where a
verb is exercised."""
from __future__ import annotations

import csv
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from contracts.errors import ConfigError
from contracts.text import CONTROL, check_text, printable

_SCRIPT = Path(sys.executable).with_name("study")
STUDY = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "study.cli"]
BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true},"
          "{phase:test,condition:placebo,trials:1,tlx:true}]")
FORMULA = "=cmd|' /C calc'!A0"
PROMPT = '=HYPERLINK("http://x","y")'
FIELDS = (f"protocol.participant_fields=[{{name:site,prompt:'{PROMPT}',"
          f"allowed:[\"{FORMULA}\",b]}}]")
RUN = ["run", "study=S", "participant=P01", "protocol=validity", "apparatus.frames.enabled=false",
       BLOCKS, FIELDS, f"metadata.site=\"{FORMULA}\""]


def _env() -> dict:
    return dict(os.environ, MUJOCO_GL="egl", OMP_NUM_THREADS="1")


def _wide_umask() -> None:  # the usual 022: the tool itself must narrow it
    os.umask(0o022)


def _study(*args: str, cwd, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(STUDY + list(args), cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=timeout, preexec_fn=_wide_umask)


def _ok(r: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert r.returncode == 0, (r.args, r.stdout[-2000:], r.stderr[-2000:])
    return r


def _one_line_error(r: subprocess.CompletedProcess, *needles: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout[-1000:], r.stderr[-1000:])
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    for n in needles:
        assert n in r.stderr, (n, r.stderr)


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory) -> Path:
    """A folder where a synthetic participant ran a two-trial session (frames off), its study was
    exported and reported, one trial was run into ``trial_out/`` and two more by a joblib
    ``--multirun`` into ``multi_out/``, all through the CLI."""
    cwd = tmp_path_factory.mktemp("pipeline")
    _ok(_study(*RUN, cwd=cwd))
    _ok(_study("export", "study=S", cwd=cwd))
    _ok(_study("report", "study=S", cwd=cwd))
    _ok(_study("trial", "out=trial_out", "apparatus.frames.enabled=false",
               "apparatus.task.timeout_s=1", cwd=cwd))
    # a --multirun's jobs run in the launcher's worker processes, not through the script's main
    _ok(_study("trial", "--multirun", "seed=0,1", "out=multi_out", "hydra/launcher=joblib",
               "hydra.launcher.n_jobs=2", "apparatus.frames.enabled=false",
               "apparatus.task.timeout_s=1", cwd=cwd))
    return cwd


# -- (2) owner only -------------------------------------------------------------------------------

def _mode(p: Path) -> int:
    return stat.S_IMODE(os.lstat(p).st_mode)


def test_everything_the_tool_writes_is_owner_only(pipeline):
    tops = [pipeline / name for name in ("studies", "reports", "trial_out", "multi_out",
                                         ".hydra-multirun")]
    seen = {"dirs": 0, "files": 0}
    wrong = []
    for top in tops:
        assert top.is_dir(), top
        for p in [top, *top.rglob("*")]:
            kind = "dirs" if p.is_dir() else "files"
            seen[kind] += 1
            want = 0o700 if kind == "dirs" else 0o600
            if _mode(p) != want:
                wrong.append(f"{oct(_mode(p))} {p.relative_to(pipeline)}")
    assert not wrong, wrong
    # the walk covered what the brief names: trial files, the export, the report
    for rel in ("studies/S/trials/P01", "studies/S/export/trials.csv", "reports/S/report.md",
                "reports/S/figures", "trial_out", "multi_out/trial_o0_t0_s1_none.trial.zip"):
        assert (pipeline / rel).exists(), rel
    assert seen["dirs"] >= 8 and seen["files"] >= 20, seen


# -- (1) text a user can trust --------------------------------------------------------------------

def _cells(path: Path) -> list[str]:
    with open(path, newline="") as fh:
        return [c for row in csv.reader(fh) for c in row]


def test_formulas_of_a_protocol_field_are_quoted_in_every_csv_cell(pipeline):
    export = pipeline / "studies" / "S" / "export"
    book = pd.read_csv(export / "codebook.csv", keep_default_na=False)
    site = book[book.column == "site"].iloc[0]
    assert site.allowed == f"'{FORMULA}, b"
    assert PROMPT in site.meaning
    participants = pd.read_csv(export / "participants.csv", keep_default_na=False)
    assert participants.site.tolist() == ["'" + FORMULA]
    assert pd.read_parquet(export / "participants.parquet").site.tolist() == [FORMULA]
    for name in ("codebook.csv", "trials.csv", "tlx.csv", "participants.csv"):
        bad = [c for c in _cells(export / name) if c[:1] in ("=", "+", "-", "@", "\t", "\r")]
        assert not bad, (name, bad)


class _Store:
    """What export_tables reads, for an imported study whose table has a formula column name."""

    name = "imp"
    imported = True

    def trials_table(self):
        return pd.DataFrame({"study": ["imp"], FORMULA: ["=1+1"], "@SUM(1)": [3]})

    def tlx_table(self, include_unconfirmed=False):
        return pd.DataFrame({"study": ["imp"]})

    def participants_table(self):
        return pd.DataFrame({"study": ["imp"]})

    def participant_fields(self):
        return []


def test_a_header_that_would_run_as_a_formula_is_quoted(tmp_path):
    from study.verbs.export import export_tables

    export_tables(_Store(), tmp_path / "out")
    with open(tmp_path / "out" / "trials.csv", newline="") as fh:
        header, row = list(csv.reader(fh))
    assert header == ["study", "'" + FORMULA, "'@SUM(1)"] and row == ["imp", "'=1+1", "3"]
    assert list(pd.read_parquet(tmp_path / "out" / "trials.parquet").columns) == [
        "study", FORMULA, "@SUM(1)"]
    book = _cells(tmp_path / "out" / "codebook.csv")
    assert "'" + FORMULA in book and FORMULA not in book


def test_printable_shows_every_control_character_as_an_escape():
    text = ("ok \x1b[31mred\x1b[0m \x1b]0;title\x07 \x9b2J tab\there\nnext \x7f \x00 "
            "\u202eevil \u2028 caf\u00e9 \u00b5 \u4e2d")
    shown = printable(text)
    assert not CONTROL.search(shown)
    assert shown == ("ok \\x1b[31mred\\x1b[0m \\x1b]0;title\\x07 \\x9b2J tab\\x09here\\x0anext "
                     "\\x7f \\x00 \\u202eevil \\u2028 caf\u00e9 \u00b5 \u4e2d")
    for code in [*range(0x20), 0x7F, *range(0x80, 0xA0)]:
        assert printable(chr(code)) == f"\\x{code:02x}"
    assert printable("plain text, 'quoted' (P01)") == "plain text, 'quoted' (P01)"


@pytest.mark.parametrize("value, why", [
    ("typo \x1b[31mred", "found \\x1b"), ("title \x1b]0;owned\x07", "found \\x1b"),
    ("two\nlines", "found \\x0a"), ("\u202eevil", "found \\u202e"), ("x" * 501, "at most 500"),
])
def test_free_text_is_refused_in_one_line(value, why):
    with pytest.raises(ConfigError) as info:
        check_text("reason", value, 500)
    msg = str(info.value)
    assert msg.startswith("reason=") and why in msg and "\n" not in msg
    assert not CONTROL.search(msg) and len(msg) < 400
    check_text("reason", "x" * 500, 500)
    check_text("reason", "typo, checked against the sheet (caf\u00e9)", 500)


@pytest.mark.parametrize("override, key", [
    (f"protocol.participant_fields=[{{name:site,prompt:'a{chr(27)}[2Jb',allowed:[a]}}]",
     "protocol.participant_fields[0].prompt="),
    ("protocol.participant_fields=[{name:site,prompt:'" + "p" * 201 + "',allowed:[a]}]",
     "protocol.participant_fields[0].prompt="),
    ("protocol.participant_fields=[{name:site,allowed:[a,'" + "v" * 65 + "']}]",
     "protocol.participant_fields[0].allowed[1]="),
    ("protocol.description='" + "d" * 1001 + "'", "protocol.description="),
])
def test_protocol_text_has_limits(override, key):
    from study.config import compose, to_object

    with pytest.raises(ConfigError) as info:
        to_object(compose("plan", [override]))
    assert str(info.value).startswith(key) and "\n" not in str(info.value)


def _audit(cwd) -> list[str]:
    return _ok(_study("correct", "study=S", "target=audit", cwd=cwd)).stdout.splitlines()


def test_a_reason_with_escape_sequences_or_too_long_is_refused_before_anything_is_written(
        pipeline):
    before = _audit(pipeline)
    base = ["correct", "study=S", "target=participant", "participant=P01", "field=site",
            "value=b", "by=AB"]
    for reason, needle in [("typo \x1b[2J\x1b[31mred", "control characters"),
                           ("typo \x1b]0;owned\x07", "control characters"),
                           ("r" * 501, "at most 500 characters")]:
        r = _study(*base, f"reason='{reason}'", cwd=pipeline)
        _one_line_error(r, "reason=", needle)
        assert "\x1b" not in r.stderr and "\x07" not in r.stderr
    # the same escape unquoted fails in Hydra's parser: its message shows it escaped too
    r = _study(*base, "reason=typo\x1b[31mred", cwd=pipeline)
    _one_line_error(r, "reason=typo\\x1b[31mred")
    assert "\x1b" not in r.stderr
    assert _audit(pipeline) == before


def test_stored_escape_sequences_are_shown_escaped(tmp_path):
    """Records stored before the check (or imported) are printed with visible escapes."""
    from harness_helpers import enroll_and_start

    from study.storage import StudyStore
    from study.storage.database import write

    with StudyStore.open(tmp_path / "studies", "S") as store:
        enroll_and_start(store, "P01")
        with write(store.conn, "AB\x1b]0;owned\x07", "typo\x1b[2J\x1b[31m red\u202e"):
            store.conn.execute("UPDATE participants SET metadata_json = ? WHERE code = 'P01'",
                               (json.dumps({"note": "\x1b[5mblink"}),))
    out = _ok(_study("correct", "study=S", "target=audit", cwd=tmp_path)).stdout
    assert not CONTROL.search(out.replace("\n", ""))
    line = [x for x in out.splitlines() if "metadata_json" in x][0]
    assert "by AB\\x1b]0;owned\\x07: typo\\x1b[2J\\x1b[31m red\\u202e" in line
    assert "blink" in line


def test_status_prints_stored_text_escaped(monkeypatch, capsys):
    from study.storage.status import StudyStatus
    from study.verbs import status

    st = StudyStatus(study="S", path="studies/S", schema_version=3, imported={
        "imported_at": "2026-01-01T00:00:00.000Z", "actor": "AB\x1b[2J",
        "sources": {"trials": {"path": "t\x1b]0;x\x07.csv"}},
        "rows": {"trials": 1, "tlx": 0, "participants": 0}})

    class Store:
        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def status(self):
            return st

    monkeypatch.setattr(status, "open_store", lambda storage, study: Store())
    status.run(type("Cfg", (), dict(storage=None, study="S"))())
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out
    assert "by AB\\x1b[2J from trials t\\x1b]0;x\\x07.csv" in out


# -- (3) staging of a killed run ------------------------------------------------------------------

def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def _stage_name(target: str, pid: int, host: str | None = None) -> str:
    from analysis.output_folder import _host

    return f".{target}.stage-{host or _host()}-{pid}-abc123_x"


def test_stale_staging_is_told_from_live_staging(tmp_path):
    from analysis.output_folder import is_staging, remove_stale_stages

    dead, live = _dead_pid(), os.getpid()
    names = {"dead": _stage_name("R", dead), "live": _stage_name("R", live),
             "other_host": _stage_name("R", dead, host="0" * 8),
             "other_target": _stage_name("Q", dead), "not_staging": ".R.abc123"}
    for key, name in names.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "f").write_text("x")
    (tmp_path / _stage_name("file.csv", dead)).write_text("partial")
    assert remove_stale_stages(tmp_path, "R") == [tmp_path / names["dead"]]
    assert sorted(p.name for p in remove_stale_stages(tmp_path)) == sorted(
        [names["other_target"], _stage_name("file.csv", dead)])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [names["live"], names["other_host"], names["not_staging"]])
    assert is_staging(names["live"]) and not is_staging(names["not_staging"])


def test_a_report_killed_mid_write_leaves_staging_that_the_next_run_removes(pipeline):
    reports = pipeline / "reports"
    out = "out=reports/K"
    for attempt in range(3):
        proc = subprocess.Popen(STUDY + ["report", "study=S", out, "overwrite=true"],
                                cwd=pipeline, env=_env(), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, preexec_fn=_wide_umask)
        staged = []
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline and not staged:
            staged = [p for p in reports.iterdir() if p.name.startswith(".K.stage-")]
            time.sleep(0.005)
        if staged and proc.poll() is None:
            time.sleep(0.05)
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()   # reaped: its pid is gone
            break
        proc.wait()
    else:
        pytest.fail("the report finished before its staging folder could be seen, 3 times")
    assert proc.returncode == -signal.SIGKILL
    left = [p for p in reports.iterdir() if p.name.startswith(".K.stage-")]
    assert left and all(str(proc.pid) in p.name for p in left)
    again = ["report", "study=S", out] + (["overwrite=true"] if (reports / "K").exists() else [])
    _ok(_study(*again, cwd=pipeline))
    assert (reports / "K" / "report.md").is_file()
    assert not [p for p in reports.iterdir() if p.name.startswith(".K.stage-")]


def test_staging_inside_a_report_folder_is_not_taken_for_a_report(pipeline):
    """A killed ``study power`` leaves ``.power.stage-...`` inside the report folder; the report
    is written as into an empty folder."""
    folder = pipeline / "reports" / "K2"
    folder.mkdir(mode=0o700)
    stage = folder / _stage_name("power", _dead_pid())
    stage.mkdir(mode=0o700)
    _ok(_study("report", "study=S", "out=reports/K2", cwd=pipeline))
    assert (folder / "report.md").is_file()
    stage.rmdir()


def test_an_export_removes_the_staging_files_of_a_killed_export(pipeline):
    export = pipeline / "studies" / "S" / "export"
    dead = export / _stage_name("trials.csv", _dead_pid())
    live = export / _stage_name("trials.csv", os.getpid())
    for p in (dead, live):
        p.write_text("partial")
        p.chmod(0o600)
    r = _study("export", "study=S", cwd=pipeline)
    _one_line_error(r, "refusing to overwrite", "overwrite=true")   # staging is no output
    _ok(_study("export", "study=S", "overwrite=true", cwd=pipeline))
    assert not dead.exists() and live.exists()
    live.unlink()
    assert not [p for p in export.iterdir() if ".stage-" in p.name]


# -- (4) every config number finite and in range --------------------------------------------------

def test_a_non_finite_rest_is_refused_at_composition_naming_the_key(tmp_path):
    r = _study("plan", "protocol=seed", "participant_index=0",
               "protocol.rest_between_blocks_s=inf", cwd=tmp_path)
    _one_line_error(r, "protocol.rest_between_blocks_s=inf is invalid", "[0, 3600] s")
    assert r.stdout == ""
    r = _study("plan", "protocol=seed", "participant_index=0",
               "protocol.blocks=[{phase:test,condition:unassisted,trials:1,rest_after_s:1e308}]",
               cwd=tmp_path)
    _one_line_error(r, "protocol.blocks[0].rest_after_s=1e+308 is invalid", "finite")
    r = _study("run", "study=S", "participant=P01", "protocol=validity",
               "protocol.rest_between_blocks_s=inf", cwd=tmp_path)
    _one_line_error(r, "protocol.rest_between_blocks_s=inf")
    assert list(tmp_path.iterdir()) == []   # nothing written: no study, no Hydra folder
