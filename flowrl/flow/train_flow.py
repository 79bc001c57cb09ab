"""``flowrl-flow-train``: train a TinyFlowNet on a teacher dataset (paper supplement "Training TinyFlowNet details").

As the authors' graphs run it: the multi-scale EPE loss (``flow_loss``), Adam (0.9, 0.999, 1e-8),
batch 8 drawn from a full shuffle of the training pairs, lr 1e-4 halved at 200k steps and every 100k after, 600k
steps, the first 5% of the pairs held out for validation. ``schedule=cpu`` scales the schedule down.

The run checkpoints ``train_state.pt`` (net, optimiser, step) every ``checkpoint_every`` steps and resumes from it;
the sampling order is a function of (seed, epoch), so a resumed run sees the batches an uninterrupted run would.
A non-finite loss stops the run with the last good checkpoint kept.

Example:
    flowrl-flow-train task=chaser2d dataset=data/flow/chaser2d_gt.h5 schedule=cpu
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from pathlib import Path

import torch
from tqdm import tqdm

from flowrl.config import FLOW_CONFIG_DIR, refuse_unknown_choices, require_config_dir
from flowrl.config_check import check_flow_train_config
from flowrl.errors import FlowrlUserError, UserValueError, report_user_errors
from flowrl.flow.dataset import FlowPairs, load_pairs
from flowrl.flow.losses import FLOW_LOSS_WEIGHTINGS, flow_loss, flow_metrics
from flowrl.modules.precision import autocast, memory_format, resolve_precision
from flowrl.modules.tinyflownet import TinyFlowNet, save_tinyflownet
from flowrl.run_checkpoint import load_checkpoint
from flowrl.run_logger import RunLogger


@dataclasses.dataclass(frozen=True)
class FlowSchedule:
    """Piecewise-constant learning rate: ``lr`` until ``first_halving`` steps, then halved every ``halving_every``."""

    steps: int = 600_000
    lr: float = 1e-4
    first_halving: int = 200_000
    halving_every: int = 100_000

    def lr_at(self, step: int) -> float:
        """The learning rate of (1-based) optimisation step ``step``: 1e-4 for step <= 200k, 5e-5 on (200k, 300k]..."""
        if step <= self.first_halving:
            return self.lr
        return self.lr * 0.5 ** math.ceil((step - self.first_halving) / self.halving_every)


class NonFiniteLossError(FlowrlUserError, RuntimeError):
    """Training stopped on a non-finite loss; the last good checkpoint is kept."""


def batch_indices(n: int, batch_size: int, step: int, seed: int) -> torch.Tensor:
    """Indices of (0-based) step ``step``'s batch: epoch ``e`` is a permutation seeded by (seed, e), cut in order."""
    per_epoch = n // batch_size
    epoch, k = divmod(step, per_epoch)
    order = torch.randperm(n, generator=torch.Generator().manual_seed(seed * 1_000_003 + epoch))
    return order[k * batch_size:(k + 1) * batch_size]


@torch.no_grad()
def predict_flow(net: TinyFlowNet, pairs: torch.Tensor, precision: str = "float32") -> torch.Tensor:
    """float32 full-resolution flow of uint8 ``pairs`` ``[N, 2C, H, W]`` in ``precision`` (bf16 | float32)."""
    fmt = memory_format(precision)
    net.to(memory_format=fmt)
    with autocast(precision):
        flow = net(pairs.float().div_(255).contiguous(memory_format=fmt))[0]
    return flow.float().contiguous()


def evaluate(net: TinyFlowNet, data: FlowPairs, batch_size: int = 500, precision: str = "float32") -> dict[str, float]:
    """Flow metrics of ``net`` on every pair of ``data`` (EPE all / moving pixels, and the zero-flow baseline),
    with the net run in ``precision`` (``"auto"``: ``flowrl.modules.precision``'s rule)."""
    precision = resolve_precision(precision)
    was_training = net.training
    net.eval()
    flows = [predict_flow(net, data.pairs[i:i + batch_size], precision) for i in range(0, len(data), batch_size)]
    net.train(was_training)
    return flow_metrics(torch.cat(flows), data.flow)


def _save_state(path: Path, net, optimizer, step: int) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"net": net.state_dict(), "optimizer": optimizer.state_dict(), "step": step}, tmp)
    os.replace(tmp, path)


def train(task: str, dataset: str | Path, out_dir: str | Path, schedule: FlowSchedule = FlowSchedule(),
          variant: str = "code", batch_size: int = 8, seed: int = 0, val_every: int = 5000,
          checkpoint_every: int = 5000, loggers=("csv",), resume: bool = True, progress: bool = True,
          config: dict | None = None, precision: str = "float32", loss_weighting: str = "code",
          max_flow: float | None = None) -> dict[str, float]:
    """Trains and returns the final validation metrics; writes ``tinyflownet.pt`` and logs under ``out_dir``.

    ``precision="bf16"`` runs the forward pass under bf16 autocast with channels-last tensors (the loss and the
    optimiser stay float32): about 3x the float32 speed on CPUs with bf16 matrix units, ~14x slower without them;
    ``"auto"`` picks bf16 only where the CPU has them (``flowrl.modules.precision``). Validation runs in the same
    precision; ``flowrl-flow-eval`` measures the saved net in the precision ``FlowTransform`` will run it in. ``loss_weighting`` is ``flow_loss``'s: ``"code"`` (the authors' mean
    over all pixels) or ``"balanced"`` (static and moving pixels weighted equally; what short CPU schedules need).
    ``max_flow`` drops the pairs across a teleport from training and validation (``load_pairs``).
    """
    precision = resolve_precision(precision)
    if loss_weighting not in FLOW_LOSS_WEIGHTINGS:
        raise UserValueError(f"unknown loss_weighting {loss_weighting!r}; expected one of {list(FLOW_LOSS_WEIGHTINGS)}")
    out_dir = Path(out_dir)
    train_data = load_pairs(dataset, expected_task=task, split="train", max_flow=max_flow)
    val_data = load_pairs(dataset, expected_task=task, split="val", max_flow=max_flow)
    if not 1 <= batch_size <= len(train_data):
        raise UserValueError(f"batch_size={batch_size} is not valid: expected 1 to the {len(train_data)} training "
                             f"pairs of {dataset}; pass e.g. batch_size=8")
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    net = TinyFlowNet(train_data.pairs.shape[1], variant=variant)
    fmt = memory_format(precision)
    net.to(memory_format=fmt)
    optimizer = torch.optim.Adam(net.parameters(), lr=schedule.lr, betas=(0.9, 0.999), eps=1e-8)
    logger = RunLogger(out_dir, "logs", loggers, config=config)
    state_path, step = out_dir / "train_state.pt", 0
    if resume and state_path.exists():
        state = load_checkpoint(state_path)
        net.load_state_dict(state["net"])
        optimizer.load_state_dict(state["optimizer"])
        step = state["step"]
        logger.resume_from(step)
    meta = {"dataset": str(dataset), "teacher": train_data.meta.teacher, "frame_gap": train_data.meta.frame_gap,
            "train_pairs": len(train_data), "val_pairs": len(val_data), "schedule": dataclasses.asdict(schedule),
            "batch_size": batch_size, "seed": seed, "precision": precision,
            "loss_weighting": loss_weighting, "max_flow": max_flow,
            "dropped_pairs": {"train": train_data.dropped, "val": val_data.dropped}}
    bar = tqdm(total=schedule.steps, initial=step, desc=f"TinyFlowNet {task}", unit="step", disable=not progress)
    losses, started = [], time.perf_counter()
    while step < schedule.steps:
        idx = batch_indices(len(train_data), batch_size, step, seed)
        pair, target = train_data.pairs[idx].float().div_(255), train_data.flow[idx]
        step += 1
        for group in optimizer.param_groups:
            group["lr"] = schedule.lr_at(step)
        with autocast(precision):
            flow, upflow = net(pair.contiguous(memory_format=fmt))
        loss = flow_loss(flow.float(), upflow.float(), target, loss_weighting)
        if not torch.isfinite(loss):
            raise NonFiniteLossError(f"TinyFlowNet loss is {loss.item()} at step {step}; the last good checkpoint "
                                     f"{state_path} is kept — lower the learning rate or check the dataset")
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
        bar.update(1)
        if step % val_every == 0 or step == schedule.steps:
            metrics = {f"val/{k}": v for k, v in evaluate(net, val_data, precision=precision).items()}
            metrics |= {"train/loss": sum(losses) / len(losses), "train/lr": schedule.lr_at(step),
                        "time/pairs_per_s": len(losses) * batch_size / (time.perf_counter() - started)}
            logger.log_metrics(metrics, step)
            bar.set_postfix(epe=f"{metrics['val/epe']:.4f}", moving=f"{metrics['val/epe_moving']:.3f}")
            losses, started = [], time.perf_counter()
        if step % checkpoint_every == 0 or step == schedule.steps:
            _save_state(state_path, net, optimizer, step)
    bar.close()
    final = evaluate(net, val_data, precision=precision)
    net.to(memory_format=torch.contiguous_format)
    save_tinyflownet(out_dir / "tinyflownet.pt", net, task, {**meta, "steps": step, "val": final})
    return final


def main() -> None:
    import hydra
    from omegaconf import OmegaConf

    refuse_unknown_choices("flowrl-flow-train", FLOW_CONFIG_DIR)

    @hydra.main(config_path=str(require_config_dir(FLOW_CONFIG_DIR)), config_name="flow_train", version_base="1.3")
    @report_user_errors("flowrl-flow-train")
    def run(cfg) -> None:
        check_flow_train_config(cfg)
        torch.set_num_threads(cfg.threads)
        metrics = train(cfg.task, cfg.dataset, cfg.out_dir, FlowSchedule(**cfg.schedule), cfg.variant, cfg.batch_size,
                        cfg.seed, cfg.val_every, cfg.checkpoint_every, tuple(cfg.loggers), cfg.resume,
                        config=OmegaConf.to_container(cfg, resolve=True), precision=cfg.precision,
                        loss_weighting=cfg.loss_weighting, max_flow=cfg.max_flow)
        print(" ".join(f"{k}={v:.4f}" for k, v in metrics.items()))

    run()


if __name__ == "__main__":
    main()
