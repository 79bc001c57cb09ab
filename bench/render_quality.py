"""How far flowrl's default ``render_quality="fast"`` image is from MuJoCo's defaults (``"paper"``), per task.

``"fast"`` switches off shadows, reflections and multisampling; ``"paper"`` keeps MuJoCo's defaults (shadows,
reflections, 4x multisampling), the flags the authors' mujoco-py rendering ran with. For each task one env per
preset, built with the same seed and MuJoCo's renderer, is driven by the same uniform random actions for
``--steps`` steps; every agent frame (84x84, both views in 3D) is compared. Reported: the fraction of pixels whose
colour differs at all, the fraction that differs by more than 8 levels in some channel (visible), and the mean
absolute difference in levels (0-255). It measures images, not time.

Run: ``MUJOCO_GL=egl python bench/render_quality.py [--tasks ...] [--steps 20] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when this file is not run as a script
from _common import git_sha, positive_int, write_json  # noqa: E402

from flowrl import keys
from flowrl.envs import TASKS, make_env

DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "render_quality.json"
VISIBLE = 8
"""Levels (of 255) above which a difference counts as visible."""


def frames(task: str, quality: str, steps: int, seed: int) -> np.ndarray:
    """``[steps + 1, C, H, W]`` uint8 agent frames of one seeded env driven by seeded uniform random actions."""
    env = make_env(task, num_envs=1, seed=seed, render_quality=quality, renderer="mujoco")
    generator = torch.Generator().manual_seed(seed)
    spec = env.action_spec
    td = env.reset()
    out = [td[keys.PIXELS][0].numpy()]
    for _ in range(steps):
        td.set(keys.ACTION, spec.space.low + (spec.space.high - spec.space.low)
               * torch.rand(spec.shape, generator=generator))
        _, td = env.step_and_maybe_reset(td)
        out.append(td[keys.PIXELS][0].numpy())
    env.close()
    return np.stack(out)


def measure(task: str, steps: int, seed: int) -> dict:
    fast, paper = (frames(task, q, steps, seed).astype(np.int16) for q in ("fast", "paper"))
    # [T, C, H, W] with C = 3 per view: a pixel differs when any of its view's 3 channels does
    diff = np.abs(fast - paper).reshape(fast.shape[0], -1, 3, *fast.shape[2:])
    per_pixel = diff.max(axis=2)
    return {"task": task, "frames": int(fast.shape[0]), "pixels_differing": float((per_pixel > 0).mean()),
            f"pixels_differing_by_more_than_{VISIBLE}": float((per_pixel > VISIBLE).mean()),
            "mean_abs_diff_levels": float(diff.mean())}


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=sorted(TASKS), choices=sorted(TASKS))
    parser.add_argument("--steps", type=positive_int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    rows = [measure(task, args.steps, args.seed) for task in args.tasks]
    columns = list(rows[0])
    print("| " + " | ".join(columns) + " |\n|" + "---|" * len(columns))
    for row in rows:
        print("| " + " | ".join(f"{row[c]:.4g}" if isinstance(row[c], float) else str(row[c]) for c in columns) + " |")
    write_json(args.out, {"date": datetime.date.today().isoformat(), "git": git_sha(), "seed": args.seed,
                          "steps": args.steps, "precision": "uint8 frames from MuJoCo's OpenGL renderer",
                          "rows": rows})
    return rows


if __name__ == "__main__":
    main()
