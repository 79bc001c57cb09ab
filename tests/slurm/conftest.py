"""A single-node SLURM cluster on localhost (munged, slurmctld, slurmd) for the launcher tests.

Everything lives in a temporary directory: the MUNGE key and socket, ``slurm.conf`` (one partition with this
machine's CPUs), state, spool and logs. Clients find it through ``SLURM_CONF``. Every daemon the fixture starts is
stopped at the end; where one cannot start (no SLURM installed, not root, ports refused), the tests skip with the
reason. Debian: ``apt-get install -y slurm-wlm munge``.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

DAEMONS = ("munged", "slurmctld", "slurmd", "sbatch", "scontrol", "squeue", "sinfo")


@dataclass
class Cluster:
    conf: Path
    partition: str
    env: dict[str, str]

    @property
    def slurmctld_log(self) -> Path:
        return self.conf.parent / "slurmctld.log"

    def sinfo(self) -> str:
        return subprocess.run(["sinfo", "-h", "-o", "%P %T %c"], env=self.env, capture_output=True, text=True,
                              timeout=10).stdout


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _slurm_conf(root: Path, host: str, cpus: int, memory_mb: int) -> str:
    """One node, one partition. ``cred_expire=10``: a requeued job waits ``cred_expire`` seconds before it may run
    again (120 by default); ``sched_interval=2``: it is then scheduled within seconds, not a minute."""
    ctld_port, slurmd_port = _free_port(), _free_port()
    return f"""ClusterName=flowrltest
SlurmctldHost={host}
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={root}/munge.sock,cred_expire=10
StateSaveLocation={root}/state
SlurmdSpoolDir={root}/spool
SlurmctldPidFile={root}/slurmctld.pid
SlurmdPidFile={root}/slurmd.pid
SlurmctldLogFile={root}/slurmctld.log
SlurmdLogFile={root}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2,bf_interval=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
KillWait=5
MinJobAge=300
NodeName={host} CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN
PartitionName=flowrltest Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""


def _wait(predicate, seconds: float, what: str, logs: list[Path]) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.5)
    tails = "; ".join(f"{p.name}: {p.read_text()[-300:]!r}" for p in logs if p.exists())
    pytest.skip(f"SLURM cannot start here: {what} not ready after {seconds:.0f} s ({tails})")


@pytest.fixture(scope="session")
def slurm_cluster(tmp_path_factory):
    missing = [d for d in DAEMONS if shutil.which(d) is None]
    if missing:
        pytest.skip(f"SLURM cannot start here: {missing} not installed (apt-get install -y slurm-wlm munge)")
    if os.geteuid() != 0:
        pytest.skip("SLURM cannot start here: slurmd must run as root to start jobs")
    root = tmp_path_factory.mktemp("slurm")
    for sub in ("state", "spool"):
        (root / sub).mkdir()
    host = socket.gethostname().split(".")[0]
    key = root / "munge.key"
    key.write_bytes(os.urandom(1024))
    key.chmod(0o600)
    conf = root / "slurm.conf"
    memory_mb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2**20 // 2  # half the machine
    conf.write_text(_slurm_conf(root, host, os.cpu_count() or 1, memory_mb))
    env = {**os.environ, "SLURM_CONF": str(conf)}
    logs = [root / "munged.log", root / "slurmctld.log", root / "slurmd.log"]
    started: list[subprocess.Popen] = []
    try:
        started.append(subprocess.Popen(
            ["munged", "-F", "--force", f"--socket={root}/munge.sock", f"--key-file={key}",
             f"--pid-file={root}/munged.pid", f"--log-file={logs[0]}", f"--seed-file={root}/munge.seed"],
            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT))
        _wait(lambda: (root / "munge.sock").exists(), 10, "munged", logs)
        started.append(subprocess.Popen(["slurmctld", "-D", "-i", "-f", str(conf)], env=env,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT))
        time.sleep(1)
        started.append(subprocess.Popen(["slurmd", "-D", "-f", str(conf)], env=env,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT))
        cluster = Cluster(conf, "flowrltest", env)
        _wait(lambda: any(p.poll() is not None for p in started) or "idle" in cluster.sinfo(), 30,
              "the node", logs)
        dead = [p.args[0] for p in started if p.poll() is not None]
        if dead:
            pytest.skip(f"SLURM cannot start here: {dead} exited ({'; '.join(p.read_text()[-300:] for p in logs if p.exists())})")
        yield cluster
    finally:
        if started:
            subprocess.run(["scancel", "--user", str(os.getuid()), "--partition", "flowrltest"], env=env,
                           capture_output=True, timeout=10)
        for proc in reversed(started):  # slurmd, slurmctld, munged: each one we started, by its own handle
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
