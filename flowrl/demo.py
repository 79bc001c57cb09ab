"""``flowrl-demo``: roll out a task with random actions and save what the agent sees as a GIF and a PNG strip."""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import torch
from tqdm import tqdm

from flowrl import keys
from flowrl.envs import TASKS, make_env
from flowrl.errors import positive_int


def agent_views(pixels: torch.Tensor, scale: int) -> np.ndarray:
    """``[T, 3k, H, W]`` uint8 -> ``[T, scale*H, scale*k*W, 3]``: the k camera views side by side, enlarged."""
    t, c, h, w = pixels.shape
    views = pixels.reshape(t, c // 3, 3, h, w).permute(0, 3, 1, 4, 2).reshape(t, h, (c // 3) * w, 3)
    return views.repeat_interleave(scale, 1).repeat_interleave(scale, 2).numpy()


def rollout_random(task: str, steps: int, seed: int, **task_kwargs) -> tuple[torch.Tensor, float, float]:
    """Returns (frames ``[steps + 1, C, H, W]``, episode return, episode score) under uniform random actions."""
    env = make_env(task, num_envs=1, seed=seed, **task_kwargs)
    torch.manual_seed(seed)
    td = env.reset()
    frames, ret, score = [td[keys.PIXELS][0]], 0.0, 0.0
    for _ in tqdm(range(steps), desc=f"{task} rollout", unit="step"):
        td[keys.ACTION] = env.action_spec.rand()
        nxt = env.step(td)["next"]
        frames.append(nxt[keys.PIXELS][0])
        ret, score = ret + float(nxt[keys.REWARD]), score + float(nxt[keys.SCORE])
        td = nxt
    env.close()
    return torch.stack(frames), ret, score


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="chaser2d", choices=sorted(TASKS))
    parser.add_argument("--steps", type=positive_int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scale", type=positive_int, default=3, help="pixel enlargement of the saved images")
    parser.add_argument("--render-quality", default="fast", choices=["fast", "paper"])
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    args = parser.parse_args(argv)
    frames, ret, score = rollout_random(args.task, args.steps, args.seed, render_quality=args.render_quality)
    views = agent_views(frames, args.scale)
    args.out.mkdir(parents=True, exist_ok=True)
    gif, png = args.out / f"{args.task}.gif", args.out / f"{args.task}.png"
    iio.imwrite(gif, views, duration=40, loop=0)
    iio.imwrite(png, np.concatenate(list(views[:: max(1, len(views) // 8)][:8]), axis=1))
    print(f"{args.task}: {args.steps} random steps, return {ret:.2f}, score {score:.0f}\nwrote {gif} and {png}")


if __name__ == "__main__":
    main()
