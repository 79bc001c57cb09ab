"""``flowrl-eval``: a trained run's agent against random policies on the same episodes, with Welch's t-tests.

The question a learning curve cannot settle by eye is whether a score is above what a policy that knows nothing
gets. This command plays ``episodes`` episodes of the run's task and input with each policy:

* ``agent``: the checkpoint's actor, deterministic (the Gaussian mean), as the periodic ``eval/score``;
* ``agent_sampled``: the checkpoint's actor sampling its actions, as during training (``train/score``);
* ``uniform``: actions uniform in the action bounds;
* ``untrained``: a freshly initialised agent of the same architecture, sampling (the run's own starting point:
  mean ≈ 0, std 1, clipped to the bounds by the env).

Every policy sees the same initial states (the env is rebuilt with the same seed for each), so the comparison is
paired by episode; the normaliser statistics are the checkpoint's, frozen. The score is the paper's (the episode sum
of the task's ``scoring_reward``); the return is the raw shaped one. Each policy after the first
is compared with the first by Welch's two-sided t-test on the scores (unequal variances; ``scipy.stats.ttest_ind``).

Example:
    flowrl-eval run_dir=outputs/train/chaser2d-diff-s0            # writes outputs/train/chaser2d-diff-s0/eval.json
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from scipy import stats
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import ExplorationType, TransformedEnv, set_exploration_type
from torchrl.envs.utils import RandomPolicy
from tqdm import tqdm

from flowrl import keys
from flowrl.config_check import POLICIES, check_eval_config
from flowrl.errors import UserFileNotFoundError, UserValueError, report_user_errors
from flowrl.first_episode import first_episodes
from flowrl.plotting.runs import CONFIG
from flowrl.run_checkpoint import (AGENT_KEYS, check_identity, identity, load_agent_state, load_checkpoint,
                                   saved_identity)
from flowrl.train import add_agent_transforms, build_agent, build_env
from flowrl.train_env import freeze_normalizers
from flowrl.transforms.episode_sum import EPISODE_RETURN, EPISODE_SCORE


def load_run(run_dir: str | os.PathLike) -> tuple[DictConfig, dict]:
    """The job config and the checkpoint of a ``flowrl-train`` run directory, checked to be the same run."""
    run_dir = Path(run_dir)
    config_path, checkpoint_path = run_dir / CONFIG, run_dir / "checkpoint.pt"
    if not config_path.is_file():
        raise UserFileNotFoundError(f"{run_dir} has no {CONFIG}; pass the directory a flowrl-train run wrote "
                                    f"(e.g. outputs/train/chaser2d-diff-s0)")
    if not checkpoint_path.is_file():
        raise UserFileNotFoundError(f"{run_dir} has no checkpoint.pt yet; let the run reach checkpoint_every_frames "
                                    f"first")
    state, cfg = load_checkpoint(checkpoint_path), OmegaConf.load(config_path)
    check_identity(saved_identity(state, run_dir, AGENT_KEYS), identity(cfg, AGENT_KEYS),
                   f"{checkpoint_path} holds another agent than {config_path} describes", "checkpoint", "config",
                   "evaluate the run directory this checkpoint came from")
    return cfg, state


def episode_results(env: TransformedEnv, policy: TensorDictModuleBase, exploration: ExplorationType,
                    progress: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Score and raw return of each instance's first episode under ``policy`` (one value per instance of the
    ``[N]``-batched ``env``, as ``flowrl.first_episode`` counts them).

    Steps all instances together until every one has ended an episode; instances that end early are reset and
    play on (their later episodes are ignored), which keeps the batch whole. Each env is built for one policy, so
    the steps after the last first end are not played.
    """
    steps = []
    ended = torch.zeros(env.batch_size, dtype=torch.bool)
    with torch.no_grad(), set_exploration_type(exploration):
        td = env.reset()
        for _ in tqdm(range(env.base_env.MAX_STEPS), desc=progress, unit="step", disable=progress is None,
                      leave=False):
            td, td_next = env.step_and_maybe_reset(policy(td))
            # Only what the metric reads: every step's images for 32 episodes would take gigabytes
            steps.append(td.select(("next", keys.DONE), ("next", EPISODE_SCORE), ("next", EPISODE_RETURN)).clone())
            ended |= td["next", keys.DONE].squeeze(-1)
            if ended.all():
                break
            td = td_next
    first = first_episodes(torch.stack(steps, dim=1))
    return first.score.double().numpy(), first.episode_return.double().numpy()


def _policy(name: str, env: TransformedEnv, agent, state: dict, source: Path):
    """``(policy, exploration)`` for one of ``POLICIES``; ``agent`` is a fresh one of the run's architecture."""
    if name == "uniform":
        return RandomPolicy(env.action_spec), ExplorationType.RANDOM
    if name == "untrained":
        return agent.actor, ExplorationType.RANDOM
    load_agent_state(agent.actor, state["actor"], source)
    return agent.actor, ExplorationType.DETERMINISTIC if name == "agent" else ExplorationType.RANDOM


def _moments(key: str, values: np.ndarray) -> dict[str, float]:
    """Mean, population std and standard error of the mean (sample std / √n) of one metric over the episodes."""
    return {f"{key}_mean": float(values.mean()), f"{key}_std": float(values.std()),
            f"{key}_sem": float(values.std(ddof=1) / np.sqrt(len(values)))}


def evaluate_run(run_dir: str | os.PathLike, episodes: int = 32, seed: int = 2_000_003,
                 policies: Sequence[str] = POLICIES, progress: bool = True) -> dict:
    """Plays ``episodes`` paired episodes per policy on ``run_dir``'s task and input; returns the summary dict.

    The summary holds, per policy, the scores and returns of every episode with their mean, std and standard
    error, and for each policy after the first Welch's t-tests of its scores (``welch_p_vs_<first>``) and of its
    returns (``welch_p_return_vs_<first>``) against the first's.
    """
    unknown = [p for p in policies if p not in POLICIES]
    if unknown or not policies:
        raise UserValueError(f"unknown policies {unknown or '(none given)'}; choose from {list(POLICIES)}")
    if episodes < 2:
        raise UserValueError(f"flowrl-eval needs episodes >= 2 for a standard error, got {episodes}")
    cfg, state = load_run(run_dir)
    results: dict[str, dict] = {}
    for name in policies:
        torch.manual_seed(seed)  # the untrained agent's initial weights and every sampled action
        env = build_env(cfg, episodes, seed)
        agent = build_agent(cfg, env)
        add_agent_transforms(env, agent)  # every policy gets the run's chain, so its saved state loads
        policy, exploration = _policy(name, env, agent, state, Path(run_dir) / "checkpoint.pt")
        env.transform.load_state_dict(state["env_transforms"])  # the run's normaliser statistics, then frozen
        freeze_normalizers(env)
        score, ret = episode_results(env, policy, exploration, progress=name if progress else None)
        env.close()
        results[name] = {"score": score.tolist(), "return": ret.tolist(), **_moments("score", score),
                         **_moments("return", ret)}
    reference = policies[0]
    for name in policies[1:]:  # the score (the paper's metric) and the shaped return (what moves first)
        for metric, key in (("score", f"welch_p_vs_{reference}"), ("return", f"welch_p_return_vs_{reference}")):
            test = stats.ttest_ind(results[reference][metric], results[name][metric], equal_var=False)
            # Identical constant samples (e.g. all zero) give NaN: no evidence of a difference
            results[name][key] = 1.0 if np.isnan(test.pvalue) else float(test.pvalue)
    return {"run_dir": str(run_dir), "task": cfg.env.name, "input": cfg.input.name, "frames": int(state["frames"]),
            "episodes": episodes, "seed": seed, "policies": results}


def _p(value: float | None) -> str:
    return "—" if value is None else f"{value:.2g}"


def format_table(summary: dict) -> str:
    """A Markdown table of the summary: mean ± standard error of score and return per policy, and Welch's p."""
    reference = next(iter(summary["policies"]))
    lines = [f"{summary['task']} / {summary['input']} after {summary['frames']:,} frames, "
             f"{summary['episodes']} paired episodes",
             f"| policy | score | return | Welch p (score) vs {reference} | Welch p (return) vs {reference} |",
             "|---|---|---|---|---|"]
    for name, r in summary["policies"].items():
        p_score, p_return = (r.get(f"welch_p{m}_vs_{reference}") for m in ("", "_return"))
        lines.append(f"| {name} | {r['score_mean']:.2f} ± {r['score_sem']:.2f} | {r['return_mean']:.1f} ± "
                     f"{r['return_sem']:.1f} | {_p(p_score)} | {_p(p_return)} |")
    return "\n".join(lines)


def main() -> None:
    import hydra

    from flowrl.config import refuse_unknown_choices, require_config_dir

    refuse_unknown_choices("flowrl-eval")

    @hydra.main(config_path=str(require_config_dir()), config_name="eval", version_base="1.3")
    @report_user_errors("flowrl-eval")
    def run(cfg: DictConfig) -> None:
        check_eval_config(cfg)
        torch.set_num_threads(cfg.threads)
        if cfg.gl_threads is not None:  # as flowrl-train: read by Mesa when the first GL context is made
            os.environ.setdefault("LP_NUM_THREADS", str(cfg.gl_threads))
        summary = evaluate_run(cfg.run_dir, cfg.episodes, cfg.seed, list(cfg.policies))
        out = Path(cfg.out)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(json.dumps(summary, indent=2))
        os.replace(tmp, out)
        print(format_table(summary))
        print(f"wrote {out}")

    run()


if __name__ == "__main__":
    main()
