"""``flowrl-flow-data``: roll out a task as the paper's supplement says and save image pairs with teacher flow.

Dynamic-object tasks run with a static arm (``no_movement``; 2D targets at speeds uniform in [0.4, 1.0]), locomotion
tasks with uniform random actions (each task class states its ``FLOW_DATASET_KWARGS``). Episodes are generated in
batches of ``batch`` instances; batch ``b`` is seeded ``seed + b * batch``, so a resumed run writes exactly what an
uninterrupted one would have.

Example:
    flowrl-flow-data task=catcher2d pairs=2000 out=data/flow/catcher2d_gt.h5
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from flowrl import keys
from flowrl.config import FLOW_CONFIG_DIR, refuse_unknown_choices, require_config_dir
from flowrl.config_check import check_flow_data_config
from flowrl.envs import TASKS, make_env
from flowrl.errors import RunExistsError, UserValueError, report_user_errors
from flowrl.flow.dataset import DatasetMeta, DatasetWriter, env_kwargs_json
from flowrl.flow.losses import flow_metrics
from flowrl.flow.teachers import classical_teacher

TEACHERS = ("gt", "classical")


def dataset_env_kwargs(task: str, overrides: dict | None = None) -> dict:
    """The env kwargs a task's flow dataset is generated with: the task's defaults, then ``overrides``."""
    return {**getattr(TASKS[task], "FLOW_DATASET_KWARGS", {}), **(overrides or {})}


def rollout_batch(task: str, num_envs: int, seed: int, steps: int, frame_gap: int, teacher: str, env_kwargs: dict
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Renders ``num_envs`` episodes of ``steps`` steps from their reset frame.

    Returns frames uint8 ``[n, steps + 1, C, H, W]``, the teacher's flow float32 ``[n, steps + 1, 2k, H, W]``
    and, for image-only teachers, the exact flow of the same frames (else None).
    """
    env = make_env(task, num_envs=num_envs, seed=seed, frame_gap=frame_gap, gt_flow=True,
                   high_res=teacher == "classical", **env_kwargs)
    actions = torch.Generator().manual_seed(seed)
    td = env.reset()
    seen = [td]
    for _ in range(steps):
        td[keys.ACTION] = torch.rand(env.action_spec.shape, generator=actions) * 2 - 1
        td = env.step(td)["next"]
        seen.append(td)
    env.close()
    frames = torch.stack([s[keys.PIXELS] for s in seen], 1).numpy()
    flow_gt = torch.stack([s[keys.FLOW_GT] for s in seen], 1).numpy()
    if teacher == "gt":
        return frames, flow_gt, None
    high = torch.stack([s[keys.PIXELS_HIGH_RES] for s in seen], 1).numpy()
    flow = np.zeros_like(flow_gt)
    size = frames.shape[-1]
    for i in range(num_envs):
        for t in range(frame_gap, steps + 1):
            flow[i, t] = classical_teacher(high[i, t - frame_gap], high[i, t], size)
    return frames, flow, flow_gt


def generate(out: Path, task: str, teacher: str = "gt", pairs: int = 20_000, frame_gap: int | None = None,
             seed: int = 0, batch: int = 8, env_kwargs: dict | None = None, overwrite: bool = False,
             progress: bool = True) -> Path:
    """Writes (or resumes) the dataset ``out``; returns its path. See the module docstring."""
    if task not in TASKS:
        raise UserValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    if teacher not in TEACHERS:
        raise UserValueError(f"unknown teacher {teacher!r}; expected one of {list(TEACHERS)}")
    for name, value in (("pairs", pairs), ("batch", batch)):  # before a .partial file exists
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise UserValueError(f"{name}={value!r} is not valid: expected a positive integer; pass e.g. {name}=8")
    out = Path(out)
    if out.exists() and not overwrite:
        raise RunExistsError(f"{out} exists; pass overwrite=true to replace it or choose another out=")
    env_kwargs = dataset_env_kwargs(task, env_kwargs)
    cls = TASKS[task]
    frame_gap = cls.DEFAULT_FRAME_GAP if frame_gap is None else int(frame_gap)
    steps = cls.MAX_STEPS
    episodes = math.ceil(pairs / (steps + 1 - frame_gap))
    meta = DatasetMeta(task=task, teacher=teacher, frame_gap=frame_gap, seed=seed, episodes=episodes, steps=steps,
                       env_kwargs=env_kwargs_json(env_kwargs))
    probe = make_env(task, num_envs=1, frame_gap=frame_gap, gt_flow=True, **env_kwargs)
    frame_shape = tuple(probe.observation_spec[keys.PIXELS].shape[1:])
    flow_shape = tuple(probe.observation_spec[keys.FLOW_GT].shape[1:])
    probe.close()
    writer = DatasetWriter(out, meta, frame_shape, flow_shape, with_gt=teacher != "gt")
    errors = []
    try:
        start = writer.complete_episodes
        bar = tqdm(total=episodes, initial=start, desc=f"{task} flow data ({teacher})", unit="episode",
                   disable=not progress)
        while start < episodes:
            n = min(batch, episodes - start)
            frames, flow, flow_gt = rollout_batch(task, n, seed + start, steps, frame_gap, teacher, env_kwargs)
            writer.write(start, frames, flow, flow_gt)
            if flow_gt is not None:
                errors.append(flow_metrics(torch.from_numpy(flow[:, frame_gap:]),
                                           torch.from_numpy(flow_gt[:, frame_gap:])))
            start += n
            bar.update(n)
        bar.close()
        for name in ("epe", "epe_moving"):  # a resumed run reports the part it generated
            if errors:
                writer.set_attr(f"teacher_{name}_vs_gt", float(np.nanmean([e[name] for e in errors])))
        return writer.finish()
    finally:
        if writer.file.id.valid:
            writer.close()


def main() -> None:
    import hydra
    from omegaconf import OmegaConf

    refuse_unknown_choices("flowrl-flow-data", FLOW_CONFIG_DIR)

    @hydra.main(config_path=str(require_config_dir(FLOW_CONFIG_DIR)), config_name="flow_data", version_base="1.3")
    @report_user_errors("flowrl-flow-data")
    def run(cfg) -> None:
        check_flow_data_config(cfg)
        path = generate(Path(cfg.out), cfg.task, cfg.teacher, cfg.pairs, cfg.frame_gap, cfg.seed, cfg.batch,
                        OmegaConf.to_container(cfg.env_kwargs), cfg.overwrite)
        print(f"wrote {path}")

    run()


if __name__ == "__main__":
    main()
