"""``flowrl-train``: PPO (Schulman et al. 2017) from pixels on a flowrl task with one of the paper's inputs.

The loop is the authors' baselines ppo2 run on TorchRL parts: a ``Collector`` over one batched
env of ``ppo.num_envs`` instances, ``GAE`` once per rollout, ``ClipPPOLoss`` over ``epochs`` x ``minibatches``
shuffled minibatches (whole env rows for the LSTM agent), Adam with a global gradient-norm clip. Every
``checkpoint_every_frames`` the run saves ``checkpoint.pt`` (agent, optimiser, normaliser statistics, frame count,
RNG state); ``resume=true`` continues from it with the CSV curves trimmed to the checkpoint, so they go on without
gaps or duplicates, and refuses a config that is another run (``flowrl.run_checkpoint``). A non-finite loss, gradient
or parameter, or a policy far beyond its action bounds, stops the run before that update is checkpointed. While a
run trains, its directory is locked (``flowrl.run_lock``): a second launch of it is refused until the first ends.

Example:
    flowrl-train env=chaser2d input=diff debug=cpu
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase, ExplorationType, TransformedEnv, set_exploration_type
from torchrl.modules import set_recurrent_mode
from tqdm import tqdm

from flowrl import keys
from flowrl.config_check import check_train_config
from flowrl.envs import make_env
from flowrl.errors import FlowrlUserError, RunExistsError, report_user_errors
from flowrl.first_episode import first_episodes
from flowrl.interruption import interruptions_kept
from flowrl.model_config import perception_network
from flowrl.modules.actor_critic import ActorCritic, make_actor_critic, recurrent_env_transforms
from flowrl.modules.trunk import resolve_precision
from flowrl.ppo_loss import make_gae, make_ppo_loss
from flowrl.rollout_gae import RolloutValueGAE, collection_policy
from flowrl.run_checkpoint import (RUN_CONFIG, apply_resumed_settings, check_identity, flat_settings, identity,
                                   load_agent_state, load_checkpoint, save_checkpoint, saved_identity,
                                   write_run_config)
from flowrl.run_lock import RunLock
from flowrl.run_logger import RunLogger, last_logged_step
from flowrl.train_env import freeze_normalizers, make_train_env
from flowrl.transforms.episode_sum import EPISODE_RETURN, EPISODE_SCORE
from flowrl.video import save_eval_video


DIVERGED_ACTION_SCALE = 100.0
"""How many times the action bounds the policy's mean action or std may reach before the run counts as diverged:
every task clips or penalises actions beyond their bounds, so such a policy only collects control penalties, while a
healthy one stays within a few bounds (``flowrl-train env=chaser2d input=image debug=cpu ppo.lr=1.0`` reaches a mean
action of 164 by frame 256, with a finite loss)."""


class TrainingDivergedError(FlowrlUserError, RuntimeError):
    """The run stopped because its agent diverged; the message says which checkpoint (if any) is kept."""


def build_env(cfg: DictConfig, num_envs: int, seed: int,
              make_base_env: Callable[..., EnvBase] = make_env) -> TransformedEnv:
    """The env of ``cfg`` (task, input mode, normalisation) with ``num_envs`` instances seeded from ``seed``;
    ``make_base_env`` builds the instances (``flowrl.train_env.make_train_env``)."""
    return make_train_env(cfg.env.name, num_envs, seed, frame_gap=cfg.env.frame_gap,
                          env_kwargs={**cfg.env.kwargs, **cfg.input.env_kwargs},
                          input_transforms=list(cfg.input.transforms), normalize_state=cfg.ppo.normalize_state,
                          scale_reward=cfg.ppo.scale_reward, gamma=cfg.ppo.gamma, device=cfg.device,
                          make_base_env=make_base_env)


def build_agent(cfg: DictConfig, env: TransformedEnv) -> ActorCritic:
    """The agent of ``cfg`` (its model's perception network, its input's image and state keys) for ``env``."""
    agent_kwargs = OmegaConf.to_container(cfg.input.agent, resolve=True)
    return make_actor_critic(env.observation_spec, env.action_spec, perception=perception_network(cfg.model),
                             precision=resolve_precision(cfg.model.precision, cfg.device), **agent_kwargs)


def add_agent_transforms(env: TransformedEnv, agent: ActorCritic) -> TransformedEnv:
    """Appends what ``agent`` needs from its env (the LSTM agent's InitTracker and state primer); returns ``env``."""
    for transform in recurrent_env_transforms(agent):
        env.append_transform(transform)
    return env


def episode_stats(data: TensorDictBase) -> dict[str, float]:
    """Mean score and raw shaped return of the episodes that ended in ``data`` (empty if none did)."""
    done = data["next", keys.DONE].squeeze(-1)
    if not done.any():
        return {}
    return {"train/score": data["next", EPISODE_SCORE].squeeze(-1)[done].mean().item(),
            "train/return": data["next", EPISODE_RETURN].squeeze(-1)[done].mean().item(),
            "train/episodes": float(done.sum())}


@torch.no_grad()
def evaluate(agent: ActorCritic, env: TransformedEnv, video_path: Path | None = None) -> dict[str, float]:
    """Runs one deterministic episode (the Gaussian mean) per eval instance; returns their mean score and return.

    The rollout always runs ``MAX_STEPS`` steps, past the instances' first episode ends (``flowrl.first_episode``):
    the eval env lives through the run, so its later evaluations start where this one leaves its instances.
    """
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(env.base_env.MAX_STEPS, agent.actor, break_when_any_done=False)
    first = first_episodes(td)
    metrics = {"eval/score": first.score.mean().item(), "eval/return": first.episode_return.mean().item()}
    if video_path is not None:
        save_eval_video(video_path, td[0, : int(first.end[0]) + 1])
    return metrics


def train(cfg: DictConfig, out_dir: str | Path, progress: bool = True, hydra_config: DictConfig | None = None, *,
          on_iteration: Callable[[int, dict[str, float]], None] | None = None,
          make_base_env: Callable[..., EnvBase] = make_env) -> dict[str, float]:
    """Trains the agent of ``cfg`` and returns the last metrics logged; everything is written under ``out_dir``.

    A fresh run records ``cfg`` (and ``hydra_config``, the launching command's Hydra config) in
    ``out_dir/.hydra/``; a resumed one checks it is the same run (``flowrl.run_checkpoint``) before it writes.

    Args:
        on_iteration: called as ``on_iteration(frames, metrics)`` at the end of every PPO iteration (collection,
            advantages, updates, evaluation if due), once its metrics are logged and before its checkpoint is
            saved: to time iterations (``bench/train.py``) or watch the metrics.
        make_base_env: builds the task's instances of the training and eval envs, called as
            ``flowrl.envs.make_env`` (the default) is (``flowrl.train_env.make_train_env``).
    """
    check_train_config(cfg)
    out_dir = Path(out_dir)
    # RunLock before anything reads or writes the run: a second launch must not touch it
    with interruptions_kept(), RunLock(out_dir):
        return _train_held(cfg, out_dir, progress, hydra_config, on_iteration, make_base_env)


def _train_held(cfg: DictConfig, out_dir: Path, progress: bool, hydra_config: DictConfig | None,
                on_iteration: Callable[[int, dict[str, float]], None] | None,
                make_base_env: Callable[..., EnvBase]) -> dict[str, float]:
    """:func:`train`, once this process holds ``out_dir``."""
    ppo = cfg.ppo
    checkpoint_path = out_dir / "checkpoint.pt"
    if not cfg.resume and (checkpoint_path.exists() or (out_dir / "logs").exists()):
        raise RunExistsError(f"{out_dir} already holds a run; pass resume=true to continue it or choose another "
                             f"hydra.run.dir")
    state = load_checkpoint(checkpoint_path) if cfg.resume and checkpoint_path.exists() else None
    if state is None and cfg.resume:
        # Without a checkpoint a resume starts over and trims the curves to frame 0. That is right for a run killed
        # before its first checkpoint (it lost less than one interval), not for curves that a checkpoint must have
        # covered (a finished run whose checkpoint.pt was not kept, e.g. one copied from a results folder).
        reached = last_logged_step(out_dir, "logs")
        if reached >= cfg.checkpoint_every_frames:
            raise RunExistsError(f"{out_dir} has curves up to frame {reached} but no checkpoint.pt to resume from; "
                                 f"resume=true would start over and drop them: restore its checkpoint.pt or train "
                                 f"in another hydra.run.dir")
    previous_config = None
    if cfg.resume and (state is not None or (out_dir / RUN_CONFIG).is_file()):
        found = saved_identity(state or {}, out_dir)
        check_identity(found, identity(cfg), f"resume=true: {out_dir} holds another run", "the run",
                       "this launch", "resume it with the settings it was started with, or start a new run in "
                       "another hydra.run.dir")
        if state is not None and "config" in state:
            previous_config = state["config"]
        elif (out_dir / RUN_CONFIG).is_file():
            previous_config = flat_settings(OmegaConf.load(out_dir / RUN_CONFIG))
    if not (out_dir / RUN_CONFIG).is_file():
        write_run_config(out_dir, cfg, hydra_config)
    frames, updates = (state["frames"], state["updates"]) if state else (0, 0)
    if frames >= cfg.total_frames:
        return {}  # a finished run that is resumed (e.g. a relaunched sweep) has nothing left to do
    torch.manual_seed(cfg.seed)

    # Environment (a resumed run reseeds its envs past the episodes it has seen) and agent
    env = build_env(cfg, ppo.num_envs, cfg.seed + frames, make_base_env)
    agent = build_agent(cfg, env)
    add_agent_transforms(env, agent)
    # One parameter list for actor and critic: they share the trunk (and, from scratch, the TinyFlowNet).
    params = list({id(p): p for m in (agent.actor, agent.value_head) for p in m.parameters()}.values())
    optimizer = torch.optim.Adam(params, lr=ppo.lr, eps=ppo.adam_eps)
    if state:
        load_agent_state(agent.actor, state["actor"], checkpoint_path)
        load_agent_state(agent.value_head, state["value_head"], checkpoint_path)
        optimizer.load_state_dict(state["optimizer"])
        apply_resumed_settings(optimizer, cfg, previous_config, out_dir, frames)  # after: the saved lr would win
        env.transform.load_state_dict(state["env_transforms"])
        torch.set_rng_state(state["torch_rng"])

    # Advantage, loss, logger, eval env
    # The feed-forward agent collects V(s) with its actions and GAE reuses them (flowrl.rollout_gae)
    rollout_values = ppo.values_from_rollout and agent.lstm is None
    gae_class = RolloutValueGAE if rollout_values else make_gae
    gae = gae_class(agent.critic, gamma=ppo.gamma, lmbda=ppo.lmbda, bootstrap_truncation=ppo.bootstrap_truncation)
    loss_module = make_ppo_loss(agent.actor, agent.value_head, clip_epsilon=ppo.clip_epsilon,
                                critic_coeff=ppo.critic_coeff, clip_value=ppo.clip_value,
                                code_advantage_norm=ppo.code_advantage_norm, value_loss=ppo.value_loss)
    logger = RunLogger(out_dir, "logs", tuple(cfg.logger.backends), config=OmegaConf.to_container(cfg, resolve=True),
                       wandb_kwargs=OmegaConf.to_container(cfg.logger.wandb))
    logger.resume_from(frames)
    eval_env = None
    if cfg.eval.episodes > 0:
        eval_env = add_agent_transforms(build_env(cfg, cfg.eval.episodes, cfg.seed + 1_000_003, make_base_env), agent)

    frames_per_batch = ppo.num_envs * ppo.steps_per_env
    policy = collection_policy(agent.actor, agent.value_head) if rollout_values else agent.actor
    # return_same_td: the collector hands out its own buffer instead of a deep copy of every rollout (~7% of a
    # diff run's time); each rollout is used up before the next one overwrites it, and the keys GAE adds go into a
    # shallow copy, so the buffer keeps the collector's own keys.
    collector = Collector(env, policy, frames_per_batch=frames_per_batch,
                          total_frames=max(cfg.total_frames - frames, frames_per_batch),
                          auto_register_policy_transforms=False,  # add_agent_transforms did it already
                          return_same_td=True)
    bar = tqdm(total=cfg.total_frames, initial=frames, desc=cfg.run_name, unit="frame", disable=not progress)
    bounds = env.action_spec.space
    action_bound = float(torch.maximum(bounds.low.abs(), bounds.high.abs()).max())
    metrics: dict[str, float] = {}
    started = time.perf_counter()
    for data in collector:
        # Advantages once per rollout, as the code computes them
        with torch.no_grad(), set_recurrent_mode(agent.lstm is not None):
            data = gae(data.clone(False))
        losses = []
        # The loss reads only the root (observation, action, old log-prob and value, advantage, target):
        # gathering "next" too would copy twice the pixels every minibatch needs.
        learn = data.exclude("next")
        for _ in range(ppo.epochs):  # PPO epochs over shuffled minibatches (whole rows for the LSTM)
            for batch in minibatches(learn, ppo.minibatches, recurrent=agent.lstm is not None):
                with set_recurrent_mode(agent.lstm is not None):
                    out = loss_module(batch)
                loss = out["loss_objective"] + out["loss_critic"]
                if not torch.isfinite(loss):
                    raise diverged(f"PPO loss is {loss.item()}", frames, checkpoint_path)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(params, ppo.max_grad_norm)
                if not torch.isfinite(grad_norm):
                    raise diverged(f"the gradient norm is {grad_norm.item()}", frames, checkpoint_path)
                optimizer.step()
                losses.append(out.select("loss_objective", "loss_critic", "kl_approx", "clip_fraction").detach())
        check_update(agent, params, batch, action_bound, frames, checkpoint_path)  # before it is saved or acts
        collector.update_policy_weights_()
        frames += data.numel()
        updates += 1
        bar.update(data.numel())
        metrics = {f"loss/{k}": v.mean().item() for k, v in torch.stack(losses).items()}
        metrics |= episode_stats(data)
        metrics["time/fps"] = data.numel() / (time.perf_counter() - started)
        if eval_env is not None and (frames % cfg.eval.every_frames < frames_per_batch or frames >= cfg.total_frames):
            video = out_dir / "videos" / f"eval_{frames:09d}.gif" if cfg.eval.video else None
            freeze_normalizers(eval_env, like=env)
            metrics |= evaluate(agent, eval_env, video)
        logger.log_metrics(metrics, frames)
        if on_iteration is not None:
            on_iteration(frames, metrics)
        if "train/score" in metrics:
            bar.set_postfix(score=f"{metrics['train/score']:.1f}")
        if frames % cfg.checkpoint_every_frames < frames_per_batch or frames >= cfg.total_frames:
            save_checkpoint(checkpoint_path, cfg, agent, optimizer, env, frames, updates)
        started = time.perf_counter()
    bar.close()
    collector.shutdown()
    if eval_env is not None:
        eval_env.close()
    return metrics


def diverged(what: str, frames: int, checkpoint_path: Path) -> TrainingDivergedError:
    """The error that stops a diverged run, saying whether a checkpoint from before the divergence exists."""
    if checkpoint_path.exists():
        kept = (f"the last good checkpoint {checkpoint_path} (frame {load_checkpoint(checkpoint_path)['frames']}) "
                f"is kept — resume from it with a lower ppo.lr (resume=true ppo.lr=...) or check the inputs")
    else:
        kept = "no checkpoint yet — start again with a lower ppo.lr or check the inputs"
    return TrainingDivergedError(f"{what} at frame {frames}; {kept}")


@torch.no_grad()
def check_update(agent: ActorCritic, params: list[torch.Tensor], batch: TensorDictBase, action_bound: float,
                 frames: int, checkpoint_path: Path) -> None:
    """Raises ``TrainingDivergedError`` if the update left a parameter non-finite, or a policy whose mean action or
    std on (part of) its last minibatch is ``DIVERGED_ACTION_SCALE`` times the action bound: divergence that stays
    finite (a too high ``ppo.lr``) and that the loss alone does not show."""
    if not all(torch.isfinite(p).all() for p in params):
        raise diverged("a parameter of the agent is non-finite after the update", frames, checkpoint_path)
    recurrent = agent.lstm is not None
    probe = batch[:1] if recurrent else batch[:32]  # a few samples suffice: divergence is not subtle
    with set_recurrent_mode(recurrent), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = agent.actor(probe.clone(recurse=False))
    loc, scale = out[keys.LOC].abs().mean().item(), out[keys.SCALE].mean().item()
    limit = DIVERGED_ACTION_SCALE * action_bound
    if not (loc <= limit and scale <= limit):
        raise diverged(f"the policy diverged (mean |action mean| {loc:.3g}, mean std {scale:.3g}; the actions are "
                       f"bounded by {action_bound:g})", frames, checkpoint_path)


def minibatches(data: TensorDictBase, count: int, recurrent: bool):
    """Shuffled minibatches of a ``[num_envs, T]`` rollout: flat samples, or whole env rows for recurrent agents."""
    if recurrent:
        return [data[idx] for idx in torch.randperm(data.shape[0]).chunk(count)]
    flat = data.reshape(-1)
    return [flat[idx] for idx in torch.randperm(flat.shape[0]).chunk(count)]


def main() -> None:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    from flowrl.config import refuse_unknown_choices, require_config_dir

    refuse_unknown_choices("flowrl-train")

    @hydra.main(config_path=str(require_config_dir()), config_name="train", version_base="1.3")
    @report_user_errors("flowrl-train")
    def run(cfg: DictConfig) -> float:
        check_train_config(cfg)  # a sweep's job: the callback checked only the sweep's base config
        torch.set_num_threads(cfg.threads)
        if cfg.gl_threads is not None:  # read by Mesa when the first GL context is made, so set before any env
            os.environ.setdefault("LP_NUM_THREADS", str(cfg.gl_threads))
        out_dir = HydraConfig.get().runtime.output_dir
        print(f"flowrl-train: run directory {out_dir}", flush=True)
        metrics = train(cfg, out_dir, hydra_config=HydraConfig.get())
        print(" ".join(f"{k}={v:.3f}" for k, v in metrics.items()))
        print(f"flowrl-train: {'finished' if metrics else 'nothing left to train'}; the run is in {out_dir}")
        return float(metrics.get("eval/score", np.nan))

    run()


if __name__ == "__main__":
    # Re-import so the Hydra task function lives in ``flowrl.train``, not ``__main__``: parallel launchers
    # (joblib, submitit) pickle it by module name.
    from flowrl.train import main as _main

    _main()
