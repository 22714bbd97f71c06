"""A real single-node Slurm cluster for the tests: munged, slurmctld and slurmd on the loopback,
with their own ``slurm.conf``, key, sockets, state and logs under one folder, one node (this
host, its CPUs), one partition, no cgroups and no accounting database.

`make setup` installs Debian's slurm-wlm and munge. Without them (or where the daemons cannot
start, e.g. not root) a test is skipped with the reason, except under CI (``CI`` set), where it
is a failure. The daemons are stopped when the cluster is closed, whatever the test's outcome.
"""
from __future__ import annotations

import getpass
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from contracts.processes import pid_alive

TOOLS = ("munged", "mungekey", "slurmctld", "slurmd", "sinfo", "sbatch", "squeue", "scancel")
PARTITION = "debug"


def require_tools() -> None:
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        _skip_or_fail(f"{', '.join(missing)} not installed (make setup installs Debian's "
                      "slurm-wlm and munge)")


def _skip_or_fail(msg: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(msg)
    pytest.skip(msg)


def _free_ports(n: int) -> list[int]:
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


class SlurmCluster:
    """A running single-node cluster under ``folder``; :meth:`env` is what a client needs
    (``SLURM_CONF``)."""

    def __init__(self, folder: Path, *, cpus: int | None = None, timeout_s: float = 60.0
                 ) -> None:
        self.folder = Path(folder)
        self.node = socket.gethostname().split(".")[0]
        self.cpus = cpus or os.cpu_count() or 1
        self.pid_files: list[Path] = []
        f = self.folder
        for sub in ("state", "spool", "log", "munge"):
            (f / sub).mkdir(parents=True, exist_ok=True)
        os.chmod(f / "munge", 0o700)
        self.conf = f / "slurm.conf"
        try:
            self._start_munge()
            self._write_conf()
            self._start(["slurmctld", "-c", "-f", str(self.conf)], f / "slurmctld.pid")
            self._start(["slurmd", "-f", str(self.conf), "-N", self.node], f / "slurmd.pid")
            self._wait_idle(timeout_s)
        except BaseException:
            self.close()
            raise

    # -- start and stop --------------------------------------------------------------------------
    def _start_munge(self) -> None:
        m = self.folder / "munge"
        subprocess.run(["mungekey", "--create", f"--keyfile={m / 'munge.key'}"], check=True,
                       capture_output=True)
        self.munge_socket = m / "munge.socket"
        self._start(["munged", f"--key-file={m / 'munge.key'}", f"--socket={self.munge_socket}",
                     f"--pid-file={m / 'munged.pid'}", f"--log-file={m / 'munged.log'}",
                     f"--seed-file={m / 'munged.seed'}", "--force"], m / "munged.pid")

    def _start(self, argv: list[str], pid_file: Path) -> None:
        self.pid_files.append(pid_file)
        r = subprocess.run(argv, capture_output=True, text=True, timeout=30,
                           env=dict(os.environ, SLURM_CONF=str(self.conf)))
        if r.returncode != 0:
            raise RuntimeError(f"{argv[0]} did not start ({r.returncode}): "
                               f"{(r.stderr or r.stdout).strip()[-500:]}")
        deadline = time.monotonic() + 15
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        if not pid_file.exists():
            raise RuntimeError(f"{argv[0]} wrote no pid file {pid_file}: "
                               f"{self.log_tail()}")

    def _write_conf(self) -> None:
        f, user = self.folder, getpass.getuser()
        ctld, slurmd = _free_ports(2)
        self.conf.write_text(f"""\
ClusterName=studytest
SlurmctldHost={self.node}(127.0.0.1)
SlurmctldPort={ctld}
SlurmdPort={slurmd}
SlurmUser={user}
SlurmdUser={user}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={self.munge_socket}
StateSaveLocation={f / 'state'}
SlurmdSpoolDir={f / 'spool'}
SlurmctldPidFile={f / 'slurmctld.pid'}
SlurmdPidFile={f / 'slurmd.pid'}
SlurmctldLogFile={f / 'log' / 'slurmctld.log'}
SlurmdLogFile={f / 'log' / 'slurmd.log'}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
InactiveLimit=0
MinJobAge=300
KillWait=2
NodeName={self.node} NodeAddr=127.0.0.1 CPUs={self.cpus} RealMemory=4000 State=UNKNOWN
PartitionName={PARTITION} Nodes={self.node} Default=YES MaxTime=INFINITE State=UP
""")

    def _wait_idle(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        state = ""
        while time.monotonic() < deadline:
            r = subprocess.run(["sinfo", "-h", "-N", "-o", "%T"], env=self.env(),
                               capture_output=True, text=True, timeout=30)
            state = r.stdout.strip()
            if state == "idle":
                return
            time.sleep(0.2)
        raise RuntimeError(f"the node is {state or 'not shown'!r} after {timeout_s:.0f} s, not "
                           f"idle: {self.log_tail()}")

    def log_tail(self, n: int = 5) -> str:
        lines = []
        for log in sorted((self.folder / "log").glob("*.log")):
            lines += [f"{log.name}: {s}" for s in log.read_text().splitlines()[-n:]]
        return " | ".join(lines)

    def close(self) -> None:
        """Stop the daemons (TERM, then KILL after a few seconds), last started first."""
        pids = []
        for pid_file in reversed(self.pid_files):
            try:
                pid = int(pid_file.read_text().split()[0])
                os.kill(pid, signal.SIGTERM)
                pids.append(pid)
            except (OSError, ValueError, IndexError):
                pass
        deadline = time.monotonic() + 10
        for pid in pids:
            while time.monotonic() < deadline and _alive(pid):
                time.sleep(0.05)
            if _alive(pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
        self.pid_files = []

    # -- clients ---------------------------------------------------------------------------------
    def env(self, **extra: str) -> dict:
        return dict(os.environ, SLURM_CONF=str(self.conf), **extra)

    def run(self, *argv: str) -> subprocess.CompletedProcess:
        return subprocess.run(list(argv), env=self.env(), capture_output=True, text=True,
                              timeout=60)


def _alive(pid: int) -> bool:
    """:func:`contracts.processes.pid_alive`, a zombie counted as gone (a daemon that exited but
    whose parent, this machine's init, has not reaped it yet)."""
    if not pid_alive(pid):
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def start_cluster(folder: Path) -> SlurmCluster:
    """The cluster, or the test skipped (a failure under CI) with the reason it cannot start."""
    require_tools()
    try:
        return SlurmCluster(folder)
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        _skip_or_fail(f"a single-node Slurm cluster could not start: {exc}")
