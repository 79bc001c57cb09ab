"""flowrl-eval: paired episodes of a run's agent and of random policies, checked against independent paths."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import torch
from scipy import stats as scipy_stats
from omegaconf import OmegaConf
from torchrl.envs import ExplorationType
from torchrl.envs.utils import RandomPolicy

from flowrl import keys
from flowrl import train as train_module
from flowrl.evaluate import POLICIES, episode_results, evaluate_run, format_table, load_run
from flowrl.plotting.runs import CONFIG
from flowrl.train_env import freeze_normalizers

TINY = ["ppo.num_envs=2", "ppo.steps_per_env=32", "total_frames=64", "eval.episodes=0", "checkpoint_every_frames=64"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A finished 64-frame Chaser2d run; train() records its job config in .hydra/ as flowrl-train does."""
    from hydra import compose, initialize_config_dir

    from flowrl.config import CONFIG_DIR

    out = tmp_path_factory.mktemp("run")
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=["env=chaser2d", "input=diff", *TINY])
    train_module.train(cfg, out, progress=False)
    assert OmegaConf.load(out / CONFIG) == cfg
    return out


def test_episode_results_are_the_first_episode_sums_of_a_plain_rollout(run_dir):
    cfg, _ = load_run(run_dir)
    env = train_module.build_env(cfg, 3, seed=5)
    torch.manual_seed(0)
    score, ret = episode_results(env, RandomPolicy(env.action_spec), ExplorationType.RANDOM)

    # Reference: the same seeds through TorchRL's rollout, summing the per-step score and reward by hand
    env = train_module.build_env(cfg, 3, seed=5)
    torch.manual_seed(0)
    td = env.rollout(env.base_env.MAX_STEPS, RandomPolicy(env.action_spec), break_when_any_done=False)
    done = td["next", keys.DONE].squeeze(-1)
    end = done.float().argmax(-1)
    for i in range(3):
        steps = td[i, : int(end[i]) + 1]
        assert score[i] == pytest.approx(steps["next", keys.SCORE].sum().item())
        # the episode sum of the raw reward, before ReturnScalingTransform rescales it
        assert ret[i] == pytest.approx(steps["next", "episode_return"][-1].item())
    assert ((score >= 0) & (score <= env.base_env.MAX_STEPS)).all()


def test_the_agent_policy_scores_as_the_training_eval_does(run_dir):
    summary = evaluate_run(run_dir, episodes=2, seed=11, policies=["agent"], progress=False)
    cfg, state = load_run(run_dir)
    env = train_module.build_env(cfg, 2, 11)
    agent = train_module.build_agent(cfg, env)
    agent.actor.load_state_dict(state["actor"])
    env.transform.load_state_dict(state["env_transforms"])
    train_env = train_module.build_env(cfg, 2, 0)
    train_env.transform.load_state_dict(state["env_transforms"])
    freeze_normalizers(env, like=train_env)
    reference = train_module.evaluate(agent, env)
    agent_result = summary["policies"]["agent"]
    assert agent_result["score_mean"] == pytest.approx(reference["eval/score"])
    assert agent_result["return_mean"] == pytest.approx(reference["eval/return"], rel=1e-5)


def test_every_policy_sees_the_same_episodes_and_gets_a_welch_test(run_dir):
    summary = evaluate_run(run_dir, episodes=2, seed=3, policies=["agent", "agent", "uniform"], progress=False)
    assert summary["frames"] == 64 and summary["task"] == "chaser2d" and summary["input"] == "diff"
    first, uniform = summary["policies"]["agent"], summary["policies"]["uniform"]
    assert 0.0 <= uniform["welch_p_vs_agent"] <= 1.0
    assert uniform["score_std"] == pytest.approx(np.std(uniform["score"]))
    assert uniform["return_sem"] == pytest.approx(np.std(uniform["return"], ddof=1) / np.sqrt(2))
    # The deterministic agent replayed on the same seed gives the same episodes exactly
    again = evaluate_run(run_dir, episodes=2, seed=3, policies=["agent"], progress=False)["policies"]["agent"]
    assert again["return"] == first["return"]
    table = format_table(summary)
    assert "| uniform |" in table and "64 frames" in table
    # The return's test beside the score's: Welch's t statistic by hand, p from Student's t with Welch's dof
    a, b = np.array(first["return"]), np.array(uniform["return"])
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    t = (a.mean() - b.mean()) / np.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    assert uniform["welch_p_return_vs_agent"] == pytest.approx(2 * scipy_stats.t.sf(abs(t), dof))
    assert "Welch p (return) vs agent" in table.splitlines()[1]
    assert f"{uniform['welch_p_return_vs_agent']:.2g} |" in table.splitlines()[-1]


def test_bad_input_gives_one_line_errors(run_dir, tmp_path):
    with pytest.raises(FileNotFoundError, match="has no .hydra/config.yaml"):
        load_run(tmp_path)
    (tmp_path / CONFIG).parent.mkdir()
    (tmp_path / CONFIG).write_text((run_dir / CONFIG).read_text())
    with pytest.raises(FileNotFoundError, match="no checkpoint.pt"):
        load_run(tmp_path)
    (tmp_path / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        load_run(tmp_path)
    with pytest.raises(ValueError, match=re.escape(f"choose from {list(POLICIES)}")):
        evaluate_run(run_dir, policies=["greedy"])
    with pytest.raises(ValueError, match="episodes >= 2"):
        evaluate_run(run_dir, episodes=1)


def test_command_line_writes_the_summary(run_dir):
    out = run_dir / "eval_cli.json"
    subprocess.run([sys.executable, "-m", "flowrl.evaluate", f"run_dir={run_dir}", "episodes=2",
                    "policies=[uniform,untrained]", f"out={out}"], check=True, capture_output=True)
    summary = json.loads(out.read_text())
    assert list(summary["policies"]) == ["uniform", "untrained"]
    assert len(summary["policies"]["untrained"]["score"]) == 2
