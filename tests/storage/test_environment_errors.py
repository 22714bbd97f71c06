"""Errors of the machine, not of the input: a full disk, a read-only folder, a file-size limit, a
malformed database, a corrupt trial file in a report. Each is one line naming the path and what
to do, a non-zero exit status, and nothing committed is touched."""
import os
import resource
import subprocess
import sys

import pytest

from harness_helpers import enroll_and_start, env, run_session, study_cli
from study.storage import StudyStore

SMALL = ["protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:false}]",
         "apparatus.task.timeout_s=20"]


def _study_run(root, *extra, preexec=None):
    return subprocess.run([sys.executable, "-m", "study.cli", "run", f"storage.root={root}",
                           "study=s", "participant=P01", *SMALL, *extra], env=env(),
                          capture_output=True, text=True, timeout=300, preexec_fn=preexec)


def _one_error_line(r, *words):
    assert r.returncode == 1, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    (line,) = [x for x in r.stderr.splitlines() if x.startswith("study ")]
    for w in words:
        assert w in line, line
    return line


@pytest.fixture
def mount_tmpfs(tmp_path):
    """mount_tmpfs(size) -> a file system of its own of that size (root only; skipped where one
    cannot be mounted)."""
    mounted = []

    def _mount(size: str):
        mnt = tmp_path / f"fs{len(mounted)}"
        mnt.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounted.append(mnt)
        return mnt

    yield _mount
    for mnt in mounted:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.fixture
def tmpfs(mount_tmpfs):
    """300 KB: the database fits, a trial file does not."""
    return mount_tmpfs("300k")


def test_a_full_disk_is_one_line_and_keeps_the_committed_trials(tmpfs):
    r = _study_run(tmpfs)
    line = _one_error_line(r, "free space")
    assert "No space left on device" in line or "disk is full" in line, line
    with StudyStore.open(tmpfs, "s", create=False) as store:
        assert store.integrity_check() == "ok"


def test_a_read_only_folder_is_one_line(mount_tmpfs):
    tmpfs = mount_tmpfs("8m")
    with StudyStore.open(tmpfs, "s") as store:
        _, session = enroll_and_start(store, "P01")
        run_session(store, session.id)
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    r = study_cli("export", f"storage.root={tmpfs}", "study=s")
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"{tmpfs / 's'} is on a read-only file system" in r.stderr, r.stderr


def test_a_file_size_limit_is_one_line(tmp_path):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (250_000, 250_000))

    r = _study_run(tmp_path, preexec=limit)
    line = _one_error_line(r, "ulimit -f")
    assert "File too large" in line or "disk I/O error" in line, line


def test_a_malformed_database_is_one_line(tmp_path):
    with StudyStore.open(tmp_path, "s") as store:
        _, session = enroll_and_start(store, "P01")
        run_session(store, session.id)
    db = tmp_path / "s" / "study.sqlite"
    data = bytearray(db.read_bytes())
    data[4096:8192] = os.urandom(4096)
    db.write_bytes(bytes(data))
    r = study_cli("status", f"storage.root={tmp_path}", "study=s")
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "study database" in r.stderr or "not a study database" in r.stderr, r.stderr
