"""How much the order of a partial reset changes the normalised robot state (StateNormTransform against the code).

The authors' vectorised env replaces a finished env's last observation by its reset observation before their
normaliser sees the batch, so at a step where some envs end, the batch of 8 (survivors' next observations and the
finished envs' reset observations) is merged into the running statistics at once and all 8 rows are normalised
with the result. Under TorchRL the step and the reset are two calls: ``StateNormTransform`` merges the survivors'
rows and normalises them at the step, then merges the reset rows and normalises those at the reset. The reset rows
come out identical; the survivors' rows of that one step are normalised without that step's reset rows in the
statistics. The statistics themselves end up the same (the merges are exact).

This script plays ``--steps`` steps of ``--task`` (8 envs, uniform random actions, the same seed for a raw env and a
``StateNormTransform`` env) and recomputes the code's order with an independent float64 numpy port of baselines'
RunningMeanStd. It reports, over the steps where only some envs ended (the tasks whose episodes end at different
times: KeepUp3d's drops; every 2D task and Catcher3d end all envs together, where the two orders coincide), the
largest and the mean absolute difference of the survivors' normalised values, and the same for the reset rows and
the final statistics, which should agree to float32 rounding. It measures values, not time; the statistics are
float64 and the states float32, as in training.

Run: ``MUJOCO_GL=egl python bench/state_norm_reset.py [--task keepup3d] [--steps 400] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

import numpy as np
import torch
from torchrl.envs import TransformedEnv

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when this file is not run as a script
from _common import git_sha, positive_int, write_json  # noqa: E402

from flowrl import keys
from flowrl.envs import TASKS, make_env
from flowrl.transforms import StateNormTransform

DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "state_norm_reset.json"
NUM_ENVS = 8


class CodeNormaliser:
    """baselines' RunningMeanStd (mean 0, var 1, count 1e-4) and VecNormalize's observation path, in numpy."""

    def __init__(self, dim: int):
        self.mean, self.var, self.count = np.zeros(dim), np.ones(dim), 1e-4

    def __call__(self, batch: np.ndarray) -> np.ndarray:
        batch = batch.astype(np.float64)
        b_mean, b_var, n = batch.mean(0), batch.var(0), len(batch)
        delta, total = b_mean - self.mean, self.count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + b_var * n + delta ** 2 * self.count * n / total) / total
        self.count = total
        return np.clip((batch - self.mean) / np.sqrt(self.var + 1e-8), -10.0, 10.0)


def measure(task: str, steps: int, seed: int) -> dict:
    raw_env = make_env(task, num_envs=NUM_ENVS, seed=seed)
    env = TransformedEnv(make_env(task, num_envs=NUM_ENVS, seed=seed), StateNormTransform())
    generator = torch.Generator().manual_seed(seed)
    low, high = env.action_spec.space.low, env.action_spec.space.high
    raw_root, root = raw_env.reset(), env.reset()
    code = CodeNormaliser(raw_root[keys.STATE].shape[-1])
    reset_diff = [np.abs(root[keys.STATE].numpy() - code(raw_root[keys.STATE].numpy())).max()]
    survivor_diff, partial_steps, ended = [], 0, 0
    for _ in range(steps):
        action = low + (high - low) * torch.rand(low.shape if low.dim() == 2 else (NUM_ENVS, *low.shape),
                                                generator=generator)
        raw_root.set(keys.ACTION, action)
        root.set(keys.ACTION, action.clone())
        raw_step, raw_root = raw_env.step_and_maybe_reset(raw_root)
        step, root = env.step_and_maybe_reset(root)
        done = raw_step["next", keys.DONE].reshape(-1).numpy()
        # The code's batch: the survivors' next observations, the finished envs' reset observations
        batch = np.where(done[:, None], raw_root[keys.STATE].numpy(), raw_step["next", keys.STATE].numpy())
        expected = code(batch)
        ended += int(done.sum())
        if done.any():
            reset_diff.append(np.abs(root[keys.STATE].numpy()[done] - expected[done]).max())
        if done.any() and not done.all():
            partial_steps += 1
            survivor_diff.append(np.abs(step["next", keys.STATE].numpy()[~done] - expected[~done]))
    flat = np.concatenate([d.reshape(-1) for d in survivor_diff]) if survivor_diff else np.zeros(0)
    stats = env.transform.stats
    return {
        "task": task, "steps": steps, "episodes_ended": ended, "partial_reset_steps": partial_steps,
        "survivor_max_abs_diff": float(flat.max()) if flat.size else 0.0,
        "survivor_mean_abs_diff": float(flat.mean()) if flat.size else 0.0,
        "survivor_max_abs_diff_first_half": float(max((d.max() for d in survivor_diff[:len(survivor_diff) // 2]),
                                                      default=0.0)),
        "survivor_max_abs_diff_second_half": float(max((d.max() for d in survivor_diff[len(survivor_diff) // 2:]),
                                                       default=0.0)),
        "reset_rows_max_abs_diff": float(max(reset_diff)),
        "final_mean_max_abs_diff": float(np.abs(stats.mean.numpy() - code.mean).max()),
        "final_var_max_rel_diff": float((np.abs(stats.var.numpy() - code.var) / code.var).max()),
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", nargs="+", default=["keepup3d"], choices=sorted(TASKS))
    parser.add_argument("--steps", type=positive_int, default=400, help="steps of all 8 envs per task")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    rows = [measure(task, args.steps, args.seed) for task in args.task]
    columns = ("task", "steps", "episodes_ended", "partial_reset_steps", "survivor_max_abs_diff",
               "survivor_mean_abs_diff", "survivor_max_abs_diff_first_half", "survivor_max_abs_diff_second_half",
               "reset_rows_max_abs_diff", "final_mean_max_abs_diff", "final_var_max_rel_diff")
    print("| " + " | ".join(columns) + " |\n|" + "---|" * len(columns))
    for row in rows:
        print("| " + " | ".join(f"{row[c]:.3g}" if isinstance(row[c], float) else str(row[c]) for c in columns) + " |")
    write_json(args.out, {"date": datetime.date.today().isoformat(), "git": git_sha(), "seed": args.seed,
                          "precision": "float32 states, float64 statistics (as in training)", "rows": rows})
    return rows


if __name__ == "__main__":
    main()
