"""RunLogger: TorchRL's CSV logger always, wandb (offline unless configured) on request, resumable without duplicates."""

from __future__ import annotations

import csv
import os
from pathlib import Path

from torchrl.record.loggers import CSVLogger, Logger

LOGGERS = ("csv", "wandb")


class RunLogger:
    """Logs scalar dicts to every backend of a run.

    CSV rows live in ``<log_dir>/<name>/scalars/<metric>.csv`` as ``step,value``. ``resume_from(step)`` first drops
    the rows past ``step`` (logged after the last checkpoint by a run that was then killed), so a resumed run's curves
    continue without gaps or duplicates.

    Args:
        log_dir: where the CSV files (and wandb's offline files) go.
        name: the run's name (e.g. task, input, seed and time).
        backends: ``("csv",)`` or ``("csv", "wandb")``; CSV is always on.
        config: the run's resolved config, stored by wandb.
        wandb_kwargs: e.g. ``{"project": "flowrl", "mode": "offline"}`` (offline by default: no account needed).
    """

    def __init__(self, log_dir: str | Path, name: str, backends=("csv",), config: dict | None = None,
                 wandb_kwargs: dict | None = None):
        unknown = sorted(set(backends) - set(LOGGERS))
        if unknown:
            raise ValueError(f"unknown logger {unknown}; expected a subset of {list(LOGGERS)}")
        self.log_dir, self.name = Path(log_dir), name
        self.csv = CSVLogger(name, log_dir=str(self.log_dir))
        for unused in ("texts", "videos"):  # made by TorchRL's CSV logger on creation, and again on first use
            try:
                (self.log_dir / name / unused).rmdir()
            except OSError:  # not empty (written to by a caller) or already gone
                pass
        self.backends: list[Logger] = [self.csv]
        if "wandb" in backends:
            from torchrl.record.loggers import WandbLogger

            kwargs = {"project": "flowrl", "offline": True, **(wandb_kwargs or {})}
            offline = kwargs.pop("offline")
            wandb = WandbLogger(name, save_dir=str(self.log_dir), offline=offline, config=config, **kwargs)
            self.backends.append(wandb)

    @property
    def scalars_dir(self) -> Path:
        return self.log_dir / self.name / "scalars"

    def resume_from(self, step: int) -> None:
        """Drops CSV rows with a step greater than ``step``, atomically per file.

        Each file's kept rows go to ``<file>.tmp`` beside it, are fsynced and renamed over the file, so a kill at
        any moment leaves either the old file or the trimmed one, never a partial one (a stale ``.tmp`` from a
        kill is overwritten by the next resume). Kept rows are written as TorchRL's CSV logger writes them, so a
        resumed run's files are byte for byte those of a run that was never interrupted.
        """
        for path in sorted(self.scalars_dir.glob("**/*.csv")):
            with path.open(newline="") as f:
                rows = [row for row in csv.reader(f) if row and int(float(row[0])) <= step]
            tmp = path.with_name(path.name + ".tmp")
            with tmp.open("w", newline="") as f:
                csv.writer(f, lineterminator="\n").writerows(rows)  # TorchRL's CSVLogger ends rows with \n
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
            _fsync_dir(path.parent)  # the rename itself survives a power cut

    def log_metrics(self, metrics: dict[str, float], step: int) -> None:
        for backend in self.backends:
            backend.log_metrics({k: float(v) for k, v in metrics.items()}, step)

    def read_scalar(self, metric: str) -> list[tuple[int, float]]:
        """Returns the CSV rows ``(step, value)`` of ``metric`` (e.g. ``"val/epe"``)."""
        path = self.scalars_dir / f"{metric}.csv"
        if not path.exists():
            return []
        return [(int(float(s)), float(v)) for s, v in csv.reader(path.open()) if s]


def last_logged_step(log_dir: str | Path, name: str) -> int:
    """The largest step of any CSV row a ``RunLogger(log_dir, name)`` has written (0 for none), read without
    creating anything: how far a run's curves reach."""
    steps = [0]
    for path in (Path(log_dir) / name / "scalars").glob("**/*.csv"):
        with path.open(newline="") as f:
            steps += [int(float(row[0])) for row in csv.reader(f) if row]
    return max(steps)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
