"""Helpers shared by the benchmark scripts in ``bench/`` (imported as ``_common``: the scripts run as files, so
their own folder is on ``sys.path``)."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

from flowrl.errors import positive_int  # noqa: F401  (the benchmarks' argparse type)


def write_json(path: Path, payload: dict) -> None:
    """Writes ``payload`` to ``path`` atomically (a temporary file, then a rename), so partial results that a
    script rewrites after every run are never left half-written by an interrupt."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")  # bench/results/*.tmp is git-ignored
    tmp.write_text(json.dumps(payload, indent=2) + "\n")
    os.replace(tmp, path)


def git_sha() -> str | None:
    """The short commit hash of the checkout the benchmark runs from (None outside git), for the results' metadata."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def cpu_seconds_of(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` (all its threads) from /proc; None where it is gone.

    A gone process has no reading: each caller says what that means for its sum (keep the last one seen, or NaN).
    """
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()  # the command name may contain spaces
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (proc(5))


class Stamps:
    """Wall and process-CPU time stamps, one as each PPO iteration ends."""

    def __init__(self):
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self._children: dict[int, float] = {}  # pid -> CPU seconds when last seen (exited workers keep theirs)

    def stamp(self) -> None:
        import multiprocessing

        self.wall.append(time.perf_counter())
        # every thread of this process (torch, llvmpipe's rasterisers) and of its env worker processes
        for child in multiprocessing.active_children():
            self._children[child.pid] = max(self._children.get(child.pid, 0.0), cpu_seconds_of(child.pid) or 0.0)
        self.cpu.append(time.process_time() + sum(self._children.values()))

    def summary(self, started: float, batch_frames: int) -> dict:
        if len(self.wall) < 2:
            raise RuntimeError(f"only {len(self.wall)} PPO iteration(s) ran; pass --frames of at least "
                               f"{2 * batch_frames} so that one is timed after the first")
        timed_frames = (len(self.wall) - 1) * batch_frames
        wall, cpu = self.wall[-1] - self.wall[0], self.cpu[-1] - self.cpu[0]
        return {"fps": timed_frames / wall, "fps_per_cpu_s": timed_frames / cpu, "timed_frames": timed_frames,
                "timed_wall_s": wall, "timed_cpu_s": cpu, "first_iteration_end_s": self.wall[0] - started,
                "iteration_s": [b - a for a, b in zip(self.wall, self.wall[1:])]}
