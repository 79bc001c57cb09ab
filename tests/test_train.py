"""flowrl-train end to end on a tiny CPU budget: every input mode runs, resume continues, NaN stops, seeds repeat."""

import subprocess
import sys

import pytest
import torch

from flowrl import train as train_module
from flowrl.config import CONFIG_DIR
from flowrl.envs import TASKS
from flowrl.modules.tinyflownet import TinyFlowNet, save_tinyflownet
from flowrl.run_logger import RunLogger

TINY = ["ppo.num_envs=2", "ppo.steps_per_env=32", "total_frames=128", "eval.episodes=0",
        "checkpoint_every_frames=64"]
INPUTS = sorted(p.stem for p in (CONFIG_DIR / "input").glob("*.yaml"))


@pytest.fixture(scope="module")
def chaser_flownet(tmp_path_factory):
    path = tmp_path_factory.mktemp("net") / "chaser2d.pt"
    save_tinyflownet(path, TinyFlowNet(6), "chaser2d")
    return path


@pytest.mark.parametrize("inp", INPUTS)
def test_every_input_mode_trains_on_cpu(inp, compose_train, chaser_flownet, tmp_path):
    extra = [f"+input.transforms.0.checkpoint={chaser_flownet}"] if inp in {"flow", "segmentation", "vector_flow"} else []
    cfg = compose_train("env=chaser2d", f"input={inp}", *TINY, *extra)
    metrics = train_module.train(cfg, tmp_path, progress=False)
    assert all(torch.isfinite(torch.tensor(v)) for k, v in metrics.items() if k.startswith("loss/"))
    assert (tmp_path / "checkpoint.pt").exists()
    assert [s for s, _ in RunLogger(tmp_path, "logs").read_scalar("loss/loss_critic")] == [64, 128]


def test_lstm_trains_with_the_all_pairs_value_loss(compose_train, tmp_path):
    """The authors' LSTM value loss through flowrl-train: [sequences, T] minibatches, the N x N critic loss."""
    cfg = compose_train("env=chaser2d", "input=lstm", "ppo.value_loss=all_pairs", *TINY)
    metrics = train_module.train(cfg, tmp_path, progress=False)
    assert metrics["loss/loss_critic"] > 0 and all(torch.isfinite(torch.tensor(v)) for v in metrics.values())


def test_eval_logs_a_score_and_writes_a_video(compose_train, tmp_path):
    cfg = compose_train("env=catcher2d", "input=diff", *TINY[:-2], "total_frames=64", "eval.episodes=2",
                        "eval.every_frames=64")
    metrics = train_module.train(cfg, tmp_path, progress=False)
    assert 0 <= metrics["eval/score"] <= TASKS["catcher2d"].MAX_STEPS
    assert len(list((tmp_path / "videos").glob("eval_*.gif"))) == 1


def test_on_iteration_sees_every_logged_iteration_and_make_base_env_builds_both_envs(compose_train, tmp_path):
    from flowrl.envs import make_env

    built, seen = [], []

    def recording_make_env(task, **kwargs):
        built.append(kwargs["num_envs"])
        return make_env(task, **kwargs)

    cfg = compose_train("env=chaser2d", "input=image", *TINY[:-2], "eval.episodes=2", "eval.every_frames=128",
                        "checkpoint_every_frames=64")
    metrics = train_module.train(cfg, tmp_path, progress=False, make_base_env=recording_make_env,
                                 on_iteration=lambda frames, logged: seen.append((frames, dict(logged))))
    assert built == [2, 2]  # the training env (ppo.num_envs) and the eval env (eval.episodes)
    assert [frames for frames, _ in seen] == [64, 128]
    assert seen[-1][1] == metrics and "eval/score" in metrics and "eval/score" not in seen[0][1]
    logged = RunLogger(tmp_path, "logs").read_scalar("loss/loss_critic")
    assert [(step, pytest.approx(value)) for step, value in logged] == [(f, m["loss/loss_critic"]) for f, m in seen]


def test_resume_continues_frame_counts_and_csv_rows(compose_train, tmp_path):
    # The first run is "killed" after its 128-frame checkpoint, having logged a row at 192 that nobody kept.
    train_module.train(compose_train("env=chaser2d", "input=image", *TINY), tmp_path, progress=False)
    RunLogger(tmp_path, "logs").log_metrics({"loss/loss_critic": 99.0}, 192)
    cfg = compose_train("env=chaser2d", "input=image", *TINY[:2], "total_frames=256", "eval.episodes=0",
                        "checkpoint_every_frames=64", "resume=true")
    train_module.train(cfg, tmp_path, progress=False)
    steps = [s for s, _ in RunLogger(tmp_path, "logs").read_scalar("loss/loss_critic")]
    assert steps == [64, 128, 192, 256]
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=True)["frames"] == 256


def poison_critic_loss(monkeypatch, value: float) -> None:
    """Makes every PPO loss that train() builds report ``value`` as its critic loss."""
    real = train_module.make_ppo_loss

    def poisoned(*args, **kwargs):
        loss = real(*args, **kwargs)
        forward = loss.forward
        loss.forward = lambda td: forward(td).set("loss_critic", torch.tensor(value))
        return loss

    monkeypatch.setattr(train_module, "make_ppo_loss", poisoned)


def test_non_finite_loss_stops_with_the_last_good_checkpoint(compose_train, tmp_path, monkeypatch):
    cfg = compose_train("env=chaser2d", "input=image", *TINY)
    train_module.train(cfg, tmp_path, progress=False)
    poison_critic_loss(monkeypatch, float("nan"))
    cfg = compose_train("env=chaser2d", "input=image", *TINY[:2], "total_frames=256", "eval.episodes=0", "resume=true")
    with pytest.raises(train_module.TrainingDivergedError, match="PPO loss is nan at frame 128; the last good"):
        train_module.train(cfg, tmp_path, progress=False)
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=True)["frames"] == 128


def test_same_seed_same_first_update(compose_train, tmp_path):
    def first_update(seed, out):
        cfg = compose_train("env=chaser2d", "input=diff", *TINY[:2], "total_frames=64", "eval.episodes=0",
                            f"seed={seed}")
        train_module.train(cfg, out, progress=False)
        return torch.load(out / "checkpoint.pt", weights_only=True)["actor"]

    a, b, c = first_update(0, tmp_path / "a"), first_update(0, tmp_path / "b"), first_update(1, tmp_path / "c")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_command_line_entry_point(tmp_path):
    out = subprocess.run([sys.executable, "-m", "flowrl.train", "env=chaser2d", "input=image", *TINY,
                          f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "checkpoint.pt").exists() and (tmp_path / "logs" / "scalars").is_dir()


def test_a_second_run_in_the_same_directory_must_resume(compose_train, tmp_path):
    cfg = compose_train("env=chaser2d", "input=image", *TINY)
    train_module.train(cfg, tmp_path, progress=False)
    with pytest.raises(FileExistsError, match="already holds a run; pass resume=true"):
        train_module.train(cfg, tmp_path, progress=False)
    # Resuming a finished run trains nothing more: the checkpoint and the curves stay as they were.
    done = compose_train("env=chaser2d", "input=image", *TINY, "resume=true")
    assert train_module.train(done, tmp_path, progress=False) == {}
    assert [s for s, _ in RunLogger(tmp_path, "logs").read_scalar("loss/loss_critic")] == [64, 128]


def test_a_non_finite_loss_before_the_first_checkpoint_says_there_is_none(compose_train, tmp_path, monkeypatch):
    poison_critic_loss(monkeypatch, float("inf"))
    with pytest.raises(train_module.TrainingDivergedError, match="PPO loss is inf at frame 0; no checkpoint yet"):
        train_module.train(compose_train("env=chaser2d", "input=image", *TINY), tmp_path, progress=False)
    assert not (tmp_path / "checkpoint.pt").exists()


def test_a_far_too_high_lr_stops_the_run_although_everything_stays_finite(compose_train, tmp_path):
    # ppo.lr=1.0 used to finish with rc 0 and a return of -1.2e7: the policy's mean action grew to ~100x its
    # bounds with a finite loss. The check after each update stops it before a checkpoint saves it.
    cfg = compose_train("env=chaser2d", "input=image", "ppo.num_envs=4", "ppo.steps_per_env=64", "total_frames=1024",
                        "eval.episodes=0", "checkpoint_every_frames=256", "ppo.lr=1.0")
    with pytest.raises(train_module.TrainingDivergedError, match="the policy diverged") as error:
        train_module.train(cfg, tmp_path, progress=False)
    message, checkpoint = str(error.value), tmp_path / "checkpoint.pt"
    frames = int(message.split(" at frame ")[1].split(";")[0])
    if checkpoint.exists():  # checkpoints every update: the one on disk is from just before the diverged update
        assert torch.load(checkpoint, weights_only=True)["frames"] == frames and f"(frame {frames}) is kept" in message
    else:
        assert frames == 0 and "no checkpoint yet" in message


def test_a_policy_far_beyond_its_bounds_stops_a_resumed_run_with_its_checkpoint_kept(compose_train, tmp_path):
    train_module.train(compose_train("env=chaser2d", "input=image", *TINY[:2], "total_frames=64", "eval.episodes=0",
                                     "checkpoint_every_frames=64"), tmp_path, progress=False)
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    bias = next(k for k, v in state["actor"].items() if k.endswith(".bias") and v.shape == (2,))  # the mean head
    state["actor"][bias] = torch.full((2,), 1e4)  # finite, and 10^4 times the action bounds
    torch.save(state, tmp_path / "checkpoint.pt")
    cfg = compose_train("env=chaser2d", "input=image", *TINY[:2], "total_frames=128", "eval.episodes=0",
                        "checkpoint_every_frames=64", "resume=true")
    with pytest.raises(train_module.TrainingDivergedError,
                       match=r"the policy diverged \(mean \|action mean\| 1e\+04.* at frame 64; the last good "
                             r"checkpoint .* \(frame 64\) is kept"):
        train_module.train(cfg, tmp_path, progress=False)
    assert torch.load(tmp_path / "checkpoint.pt", weights_only=True)["frames"] == 64


def test_a_non_finite_parameter_after_an_update_stops_the_run(compose_train, tmp_path):
    cfg = compose_train("env=chaser2d", "input=image", *TINY)
    env = train_module.build_env(cfg, 2, 0)
    agent = train_module.build_agent(cfg, env)
    batch = env.rollout(4, agent.actor)
    params = list(agent.actor.parameters())
    train_module.check_update(agent, params, batch, 1.0, 32, tmp_path / "checkpoint.pt")  # a healthy agent passes
    with torch.no_grad():
        params[0][(0,) * params[0].dim()] = float("nan")  # not view(-1): bf16 makes conv weights channels-last
    with pytest.raises(train_module.TrainingDivergedError, match="a parameter of the agent is non-finite .* frame 32"):
        train_module.check_update(agent, params, batch, 1.0, 32, tmp_path / "checkpoint.pt")


def test_an_interruption_during_the_ppo_loss_leaves_train_as_itself(compose_train, tmp_path, monkeypatch):
    """submitit's timeout handler requeues a SLURM job and calls ``sys.exit`` wherever the run is: in the PPO loss,
    that is inside tensordict's ``to_module`` context, whose exit used to turn it into a RuntimeError that Hydra
    records as a failed job. The interruption must leave ``train`` as the same SystemExit, with its exit code."""
    real = train_module.make_ppo_loss

    def interrupted(*args, **kwargs):
        loss = real(*args, **kwargs)

        def exit_in_the_loss(module, inputs):
            if torch.is_grad_enabled():  # the loss's forward pass; collection and GAE run without grad
                sys.exit(-7)

        first_conv = next(m for m in loss.actor_network.modules() if isinstance(m, torch.nn.Conv2d))
        first_conv.register_forward_pre_hook(exit_in_the_loss)
        return loss

    monkeypatch.setattr(train_module, "make_ppo_loss", interrupted)
    cfg = compose_train("env=chaser2d", "input=image", *TINY)
    with pytest.raises(SystemExit) as exited:
        train_module.train(cfg, tmp_path, progress=False)
    assert exited.value.code == -7
    assert not (tmp_path / "checkpoint.pt").exists()  # it stopped in the first update, before any checkpoint
