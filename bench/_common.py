"""Helpers shared by the benchmark scripts in ``bench/`` (imported as ``_common``: the scripts run as files, so
their own folder is on ``sys.path``)."""

from __future__ import annotations

import json
import os
import subprocess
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

