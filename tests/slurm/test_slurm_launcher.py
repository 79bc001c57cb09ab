"""``flowrl-train -m ... hydra/launcher=slurm`` on a real (single-node, localhost) SLURM cluster.

Two runs of one sweep: a short one that ends within its time limit, and a longer one whose time limit is cut, once
it is running, to less than its run needs, so that SLURM stops it. submitit catches SLURM's warning signal
(``--signal=USR2@signal_delay_s``), requeues the job, and the requeued job resumes from the run's ``checkpoint.pt``
(``resume=true``). Both runs must end with complete CSV curves: one row per PPO update, no gap, no duplicate.
"""

import csv
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FRAMES_PER_UPDATE = 4 * 64  # debug=cpu: 4 envs x 64 steps
SHORT, LONG = 512, 8192
"""Frames of the two runs; the long one is job 1 of the array (the sweep's second value)."""


def _steps(csv_path: Path) -> list[int]:
    return [int(float(row[0])) for row in csv.reader(csv_path.open()) if row]


def _squeue(env: dict) -> dict[str, str]:
    out = subprocess.run(["squeue", "-h", "-o", "%i %T"], env=env, capture_output=True, text=True, timeout=10).stdout
    return dict(line.split() for line in out.splitlines() if line.strip())


def _cut_time_limit_once(env: dict, run_dir: Path, stop: threading.Event, log: list[str]) -> None:
    """When the long run has its first checkpoint, cut its job's limit to 1 minute (SLURM warns it 10 s + one
    30-s check period before the end); once it is requeued, give the limit back so the resumed job can finish."""
    cut = False
    while not stop.wait(1.0):
        jobs = _squeue(env)
        job = next((j for j in jobs if j.endswith("_1")), None)
        if job is None:
            continue
        if not cut and jobs[job] == "RUNNING" and (run_dir / "checkpoint.pt").exists():
            subprocess.run(["scontrol", "update", f"JobId={job}", "TimeLimit=1"], env=env, check=True, timeout=10)
            log.append(f"cut {job}")
            cut = True
        elif cut and jobs[job] in ("PENDING", "REQUEUED", "REQUEUE_HOLD"):
            subprocess.run(["scontrol", "update", f"JobId={job}", "TimeLimit=10"], env=env, check=True, timeout=10)
            log.append(f"restored {job}")
            return


def test_sweep_on_slurm_requeues_the_job_past_its_time_limit_and_resumes(slurm_cluster, tmp_path):
    sweep = tmp_path / "sweep"
    env = {**slurm_cluster.env, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "WANDB_MODE": "offline"}
    cmd = [sys.executable, "-m", "flowrl.train", "-m", "env=chaser2d", "input=image", "debug=cpu",
           "hydra/launcher=slurm", f"total_frames={SHORT},{LONG}", "resume=true", "eval.video=false",
           "eval.every_frames=4096", f"checkpoint_every_frames={FRAMES_PER_UPDATE}", "run_name=f${total_frames}",
           f"hydra.sweep.dir={sweep}", f"hydra.launcher.partition={slurm_cluster.partition}",
           "hydra.launcher.timeout_min=10", "hydra.launcher.signal_delay_s=10", "hydra.launcher.cpus_per_task=1",
           "hydra.launcher.mem_gb=2", "hydra.launcher.max_num_timeout=3"]
    stop, actions = threading.Event(), []
    watcher = threading.Thread(target=_cut_time_limit_once, args=(env, sweep / f"f{LONG}", stop, actions))
    watcher.start()
    try:
        done = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=400)
    finally:
        stop.set()
        watcher.join()
    err_logs = sorted((sweep / ".submitit").glob("*/*_log.err"))
    tails = "\n".join(p.read_text()[-1500:] for p in err_logs)
    assert done.returncode == 0, done.stderr[-2000:] + tails
    assert actions == ["cut 1_1", "restored 1_1"], actions
    for total in (SHORT, LONG):
        steps = _steps(sweep / f"f{total}" / "logs" / "scalars" / "loss" / "loss_objective.csv")
        assert steps == list(range(FRAMES_PER_UPDATE, total + 1, FRAMES_PER_UPDATE)), (total, steps)
    ctld_log = slurm_cluster.slurmctld_log.read_text()  # SLURM's own record of what it did
    assert ctld_log.count("Requeuing JobId=1_1(") >= 1 and "Requeuing JobId=1_0(" not in ctld_log
