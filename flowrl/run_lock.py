"""One process at a time per run directory: a second launch of a run that is still training is refused.

Two processes training the same directory (a sweep relaunched while the first one still runs, a SLURM requeue beside
a manual resume) would both append to its curves and overwrite each other's checkpoints. ``RunLock`` takes an
exclusive ``flock`` on ``<run_dir>/.flowrl-train.lock`` for as long as the run trains. The kernel drops the lock
when its process ends, however it ends, so a killed run never leaves a stale lock behind and resumes at once.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import time
import warnings
from pathlib import Path

from flowrl.errors import RunExistsError

LOCK_NAME = ".flowrl-train.lock"


class RunLockedError(RunExistsError):
    """Another process is training the run directory right now."""


class RunLock:
    """``with RunLock(run_dir):`` holds ``run_dir`` for this process, or raises :class:`RunLockedError`.

    The lock file names its holder (pid, host, start time) so that the error can say who holds it. On a file system
    without ``flock`` (some network mounts) the run goes on unlocked, with a warning.
    """

    def __init__(self, run_dir: str | os.PathLike):
        self.path = Path(run_dir) / LOCK_NAME
        self.fd: int | None = None

    def __enter__(self) -> RunLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 200).decode(errors="replace").strip() or "a process that did not say who it is"
            os.close(fd)
            raise RunLockedError(f"{self.path.parent} is being trained by another process ({holder}); wait for it to "
                                 f"finish or stop it before launching this run again") from None
        except OSError as error:
            if error.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS):
                os.close(fd)
                raise
            warnings.warn(f"{self.path.parent}: this file system cannot lock files ({error.strerror}), so nothing "
                          f"stops a second launch of this run from training it at the same time", stacklevel=2)
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%d %H:%M:%S')}"
                     .encode())
        self.fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the last descriptor releases the flock
            self.fd = None
