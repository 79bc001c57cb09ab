"""A run directory is trained by one process at a time; the lock goes with its process, however that ends."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from flowrl import train as train_module
from flowrl.errors import RunExistsError
from flowrl.run_lock import LOCK_NAME, RunLock, RunLockedError

TINY = ("total_frames=128", "ppo.num_envs=2", "ppo.steps_per_env=32", "eval.episodes=0")


def test_a_held_run_is_refused_naming_its_holder_and_free_again_once_released(tmp_path):
    with RunLock(tmp_path / "run"):
        with pytest.raises(RunLockedError, match=rf"run is being trained by another process \(pid {os.getpid()} on "):
            RunLock(tmp_path / "run").__enter__()
    with RunLock(tmp_path / "run") as lock:  # released by the first one's exit
        assert lock.fd is not None
    assert issubclass(RunLockedError, RunExistsError)  # one line on the command line, as every user error


def test_a_killed_holder_leaves_no_stale_lock(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import time
        from flowrl.run_lock import RunLock
        with RunLock({str(tmp_path)!r}):
            print("held", flush=True)
            time.sleep(600)
        """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RunLockedError, match=rf"pid {holder.pid} on "):
            RunLock(tmp_path).__enter__()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
    assert (tmp_path / LOCK_NAME).exists()  # the file stays; the kernel dropped the lock with the process
    with RunLock(tmp_path):
        pass


def test_train_refuses_a_run_another_process_trains_before_writing_anything(compose_train, tmp_path):
    cfg = compose_train("env=chaser2d", "input=image", *TINY, "resume=true")
    with RunLock(tmp_path):
        with pytest.raises(RunLockedError, match="wait for it to finish or stop it"):
            train_module.train(cfg, tmp_path, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == [LOCK_NAME]  # no config, curves or checkpoint written
    train_module.train(cfg, tmp_path, progress=False)  # the same launch goes ahead once the directory is free
    assert (tmp_path / "checkpoint.pt").exists()
