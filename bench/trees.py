"""Training frames/s of two revisions of flowrl, interleaved in one run: does a change make ``flowrl-train`` faster?

Each revision is checked out into a temporary git worktree. Every timed run is a fresh subprocess with that worktree
first on ``PYTHONPATH``. It composes that tree's own ``train`` config with the given overrides, and calls its
``flowrl.train.train`` with evaluation and checkpoints off. Each PPO iteration (collect, advantages, updates,
logging) is time-stamped as it ends (``train(on_iteration=...)``). The rate runs from the end of the first
iteration to the end of the last, so start-up is excluded. There are two rates:

* frames per wall-clock second;
* frames per CPU-second of the process, which other jobs on a shared machine disturb much less.

The runs are interleaved repeat by repeat (old, new, old, new, ...). The ratio new / old is taken within each
repeat, and the table shows the median [min-max] over repeats. Timings are reported, never asserted. The table
says which precision ran and why (``model.precision``, decided from the CPU).

Run: ``MUJOCO_GL=egl python bench/trees.py OLD NEW [--overrides experiment=cpu_learning input=diff] [--frames 7168]
[--repeats 3] [--out PATH]``. OLD and NEW are any git revisions; ``WORKTREE`` means the working tree as it is.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import Stamps, git_sha, positive_int, write_json

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "bench" / "results" / "trees.json"
WORKTREE = "WORKTREE"
FIXED = ["eval.episodes=0", "checkpoint_every_frames=1000000000", "logger.backends=[csv]"]
"""Overrides every timed run gets: no evaluation episodes, no checkpoint, CSV logging only."""


def child(overrides: list[str], frames: int) -> None:
    """Runs one training in this process (the tree on ``PYTHONPATH``) and prints its rates as JSON."""
    from hydra import compose, initialize_config_dir

    import flowrl
    from flowrl.config import CONFIG_DIR
    from flowrl.modules.precision import precision_choice
    from flowrl.train import train

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, *FIXED, f"total_frames={frames}"])
    stamps, started = Stamps(), time.perf_counter()
    with tempfile.TemporaryDirectory() as out_dir:
        train(cfg, out_dir, progress=False, on_iteration=lambda *_: stamps.stamp())
    rates = stamps.summary(started, cfg.ppo.num_envs * cfg.ppo.steps_per_env)  # refuses a single iteration
    precision, why = precision_choice(cfg.model.precision)
    print(json.dumps({"tree": str(Path(flowrl.__file__).parents[1]), "fps": rates["fps"],
                      "fpcs": rates["fps_per_cpu_s"], "frames_timed": rates["timed_frames"],
                      "precision": precision, "precision_reason": why}))


def checkout(revision: str, parent: Path) -> Path:
    """The source tree of ``revision``: a detached worktree under ``parent``, or the repository for WORKTREE."""
    if revision == WORKTREE:
        return REPO
    path = parent / revision.replace("/", "_")
    subprocess.run(["git", "worktree", "add", "--detach", "--force", str(path), revision], cwd=REPO, check=True,
                   capture_output=True)
    return path


def timed_run(tree: Path, overrides: list[str], frames: int, timeout: float) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, __file__, "--child", *overrides, "--frames", str(frames)], env=env,
                         capture_output=True, text=True, timeout=timeout, cwd=tempfile.gettempdir())
    if out.returncode != 0:
        raise SystemExit(f"bench/trees.py: the run in {tree} failed:\n{out.stderr[-3000:]}")
    result = json.loads(out.stdout.strip().splitlines()[-1])
    if Path(result["tree"]).resolve() != tree.resolve():  # an installed flowrl must not shadow the tree under test
        raise SystemExit(f"bench/trees.py: the run meant for {tree} imported flowrl from {result['tree']}")
    return result


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.2f} [{min(values):.2f}-{max(values):.2f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", nargs="?", help="the baseline revision (git), or WORKTREE")
    parser.add_argument("new", nargs="?", help="the revision to compare (git), or WORKTREE")
    parser.add_argument("--overrides", nargs="*", default=["experiment=cpu_learning", "input=diff"],
                        help="train config overrides (both trees must know them)")
    parser.add_argument("--frames", type=positive_int, default=7 * 1024, help="frames per timed run")
    parser.add_argument("--repeats", type=positive_int, default=3, help="interleaved repeats of each tree")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds allowed per run")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="where to write the JSON results")
    parser.add_argument("--child", nargs="*", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child, args.frames)
        return
    if args.old is None or args.new is None:
        parser.error("give two revisions, e.g. bench/trees.py HEAD~1 WORKTREE")

    with tempfile.TemporaryDirectory() as parent:
        trees = {"old": checkout(args.old, Path(parent)), "new": checkout(args.new, Path(parent))}
        try:
            repeats = []
            for repeat in range(args.repeats):
                runs = {side: timed_run(tree, args.overrides, args.frames, args.timeout) for side, tree in trees.items()}
                repeats.append(runs)
                print(f"repeat {repeat + 1}/{args.repeats}: old {runs['old']['fps']:.1f}, new {runs['new']['fps']:.1f} "
                      f"frames/s", flush=True)
        finally:
            for tree in trees.values():
                if tree != REPO:
                    subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=REPO, capture_output=True)

    ratio = {rate: [r["new"][rate] / r["old"][rate] for r in repeats] for rate in ("fps", "fpcs")}
    first = repeats[0]["new"]
    print(f"\n`{' '.join(args.overrides)}`, {args.frames} frames a run, {args.repeats} interleaved repeats; "
          f"precision {first['precision']} ({first['precision_reason']})")
    print("| rate | old | new | new / old |\n|---|---|---|---|")
    for rate, label in (("fps", "frames/s"), ("fpcs", "frames/CPU-s")):
        old = spread([r["old"][rate] for r in repeats])
        new = spread([r["new"][rate] for r in repeats])
        print(f"| {label} | {old} | {new} | {spread(ratio[rate])} |")
    write_json(args.out, {"date": datetime.date.today().isoformat(), "git": git_sha(), "old": args.old,
                          "new": args.new, "overrides": args.overrides, "frames": args.frames, "repeats": repeats,
                          "ratio_new_over_old": ratio, "precision": first["precision"],
                          "precision_reason": first["precision_reason"]})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
