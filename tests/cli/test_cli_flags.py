"""Hydra's flags through ``study VERB ...``: ``--cfg``, ``--version``, ``--shell-completion``,
and their user errors as one line."""
from __future__ import annotations

from importlib.metadata import version

import pytest
from harness_helpers import one_line_error, study_cli


@pytest.mark.parametrize("args", [
    ["status", "--cfg", "job"],
    ["status", "-c", "job"],
    ["status", "--cfg=job"],
    ["status", "study=s1", "--cfg", "job", "storage.root=/tmp/x"],  # flags among overrides
])
def test_cfg_job_prints_the_composed_config(args):
    r = study_cli(*args)
    assert r.returncode == 0, r.stderr
    assert "storage:" in r.stdout and "busy_timeout_s: 60.0" in r.stdout
    assert "hydra:" not in r.stdout
    if "study=s1" in args:
        assert "study: s1" in r.stdout and "root: /tmp/x" in r.stdout


def test_cfg_hydra_and_all():
    r = study_cli("status", "--cfg", "hydra")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("hydra:") and "busy_timeout_s" not in r.stdout
    r = study_cli("status", "--cfg", "all")
    assert r.returncode == 0, r.stderr
    assert "hydra:" in r.stdout and "busy_timeout_s: 60.0" in r.stdout


def test_cfg_job_needs_no_required_value_but_refuses_a_bad_key():
    r = study_cli("run", "--cfg", "job")  # study and participant are required to run, not to show
    assert r.returncode == 0, r.stderr
    assert "study: ???" in r.stdout
    line = one_line_error(study_cli("status", "--cfg", "job", "bad_key=1"))
    assert "'bad_key'" in line and "study, storage" in line
    line = one_line_error(study_cli("status", "--cfg", "everything"))
    assert "'everything'" in line and "job" in line and "hydra" in line


def test_bad_flags_are_one_line():
    assert "--nosuchflag" in one_line_error(study_cli("status", "--nosuchflag"))
    line = one_line_error(study_cli("--cfg", "job"))
    assert "after the verb" in line
    line = one_line_error(study_cli("status", "--multirun", "--cfg", "job"))
    assert "--multirun" in line and "--cfg" in line


@pytest.mark.parametrize("args", [["--version"], ["status", "--version"],
                                  ["run", "study=s", "--version"]])
def test_version_is_the_packages(args):
    r = study_cli(*args)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"assistance-study {version('assistance-study')}"
    assert r.stdout.strip() == "assistance-study 0.1.0"


@pytest.mark.parametrize("args, needle", [
    (["status", "--shell-completion"], "install=SHELL"),
    (["status", "-sc", "install=tcsh"], "'tcsh'"),
    (["--shell-completion", "bash"], "install=SHELL"),
    (["status", "-sc", "install=bash", "query=bash"], "install=SHELL"),
])
def test_shell_completion_misuse_is_one_line(args, needle):
    assert needle in one_line_error(study_cli(*args))


def test_shell_completion_installs_and_answers_for_all_verbs():
    r = study_cli("status", "--shell-completion", "install=bash")
    assert r.returncode == 0, r.stderr
    assert "hydra_bash_completion" in r.stdout
    assert r.stdout.rstrip().splitlines()[-1].endswith("hydra_bash_completion study")

    def query(line: str) -> list[str]:
        from harness_helpers import env, study_process

        r = study_process("-sc", "query=bash",
                          environ=env(COMP_LINE=line, COMP_POINT=str(len(line))))
        assert r.returncode == 0, r.stderr
        return r.stdout.split()

    assert query("study sta") == ["status"]
    assert "correct" in query("study ") and "demos" in query("study ")
    assert "storage.root=" in query("study status storage.")
    assert query("study run protocol=") == ["protocol=calibrate", "protocol=seed",
                                            "protocol=seed_placebo", "protocol=validity"]
    assert query("study nosuchverb x") == []
