"""A run stays what it was first launched as: refused launches change nothing, checkpoints know their run,
resume applies what may change (and logs it) and refuses the rest, older checkpoints still resume and evaluate."""

import hashlib
import logging

import pytest
import torch
from omegaconf import OmegaConf

from flowrl import train as train_module
from flowrl.errors import FlowrlUserError
from flowrl.evaluate import evaluate_run, load_run
from flowrl.run_checkpoint import CHANGES_LOG, RUN_CONFIG
from flowrl.run_lock import LOCK_NAME
from flowrl.run_logger import RunLogger

TINY = {"ppo.num_envs": 2, "ppo.steps_per_env": 32, "total_frames": 64, "eval.episodes": 0,
        "checkpoint_every_frames": 64}


def tiny(**changes) -> list[str]:
    """The overrides of a tiny run, with ``changes`` (``__`` for ``.``: ``ppo__lr=5e-5``)."""
    settings = TINY | {k.replace("__", "."): v for k, v in changes.items()}
    return [f"{k}={v}" for k, v in settings.items()]
NEW_FIELDS = ("identity", "agent_shapes", "config")
"""What this format added to checkpoint.pt; an older checkpoint is one without them."""


def file_hashes(root):
    """Every file of the run but the lock, which names whichever launch held the directory last."""
    return {p.relative_to(root): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != LOCK_NAME}


def curve_steps(run_dir):
    return [s for s, _ in RunLogger(run_dir, "logs").read_scalar("loss/loss_critic")]


@pytest.fixture(scope="module")
def chaser_image_run(tmp_path_factory):
    """A finished 64-frame Chaser2d run from pixels (copied by the tests that change it)."""
    from hydra import compose, initialize_config_dir

    from flowrl.config import CONFIG_DIR

    out = tmp_path_factory.mktemp("run")
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=["env=chaser2d", "input=image", *tiny()])
    train_module.train(cfg, out, progress=False)
    return out


@pytest.fixture
def run_copy(chaser_image_run, tmp_path):
    import shutil

    return shutil.copytree(chaser_image_run, tmp_path / "run")


def test_a_refused_launch_leaves_every_file_of_the_run_byte_identical(run_copy, command):
    before = file_hashes(run_copy)
    for extra in (["env=catcher2d"], ["env=catcher2d", "resume=true"]):
        code, err = command(train_module.main, *tiny(), "input=image", *extra, f"hydra.run.dir={run_copy}")
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert file_hashes(run_copy) == before
    assert "env.name: 'chaser2d' (the run) vs 'catcher2d' (this launch)" in err
    cfg, _ = load_run(run_copy)  # flowrl-eval still sees the run's own task
    assert cfg.env.name == "chaser2d"


def test_resume_refuses_another_task_input_or_rollout_shape(run_copy, compose_train):
    before = file_hashes(run_copy)
    for change, named in ((["env=catcher2d", "input=image"], "env.name"), (["input=diff"], "input.name"),
                          (["input=image", "ppo.num_envs=4"], "ppo.num_envs"),
                          (["input=image", "model=residual"], "model.perception")):
        overrides = [o for o in tiny(total_frames=128) if o.split("=")[0] not in {c.split("=")[0] for c in change}]
        cfg = compose_train(*overrides, "resume=true", *change)
        with pytest.raises(FlowrlUserError, match=f"holds another run — {named}: "):
            train_module.train(cfg, run_copy, progress=False)
    assert file_hashes(run_copy) == before  # nothing trained, trimmed or rewritten


def test_resume_applies_a_changed_lr_to_the_optimizer_and_logs_it(run_copy, compose_train, monkeypatch):
    lrs = []
    step = torch.optim.Adam.step

    def recording_step(self, *args, **kwargs):
        lrs.append({g["lr"] for g in self.param_groups})
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", recording_step)
    cfg = compose_train("env=chaser2d", "input=image", *tiny(total_frames=128, ppo__lr=5e-5), "resume=true")
    train_module.train(cfg, run_copy, progress=False)
    assert lrs and all(groups == {5e-5} for groups in lrs)  # the saved param groups (lr 1e-4) did not win
    state = torch.load(run_copy / "checkpoint.pt", weights_only=True)
    assert {g["lr"] for g in state["optimizer"]["param_groups"]} == {5e-5}
    changes = (run_copy / CHANGES_LOG).read_text().splitlines()
    assert [line.split(": ", 1)[1] for line in changes] == ["ppo.lr: 0.0001 -> 5e-05", "total_frames: 64 -> 128"]
    assert "resume at frame 64" in changes[0]
    assert OmegaConf.load(run_copy / RUN_CONFIG).ppo.lr == 1e-4  # the run's first launch stays on record


def test_an_old_format_checkpoint_still_resumes_and_evaluates(run_copy, compose_train, caplog):
    path = run_copy / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    torch.save({k: v for k, v in state.items() if k not in NEW_FIELDS}, path)
    summary = evaluate_run(run_copy, episodes=2, seed=1, policies=["agent"], progress=False)
    assert summary["task"] == "chaser2d" and summary["frames"] == 64
    # Its identity comes from the run's saved config: another task is still refused ...
    wrong = compose_train("env=catcher2d", "input=image", *tiny(total_frames=128), "resume=true")
    with pytest.raises(FlowrlUserError, match="env.name: 'chaser2d' \\(the run\\) vs 'catcher2d'"):
        train_module.train(wrong, run_copy, progress=False)
    # ... and the same run resumes, its curves going on where the checkpoint ends.
    cfg = compose_train("env=chaser2d", "input=image", *tiny(total_frames=128), "resume=true")
    train_module.train(cfg, run_copy, progress=False)
    assert curve_steps(run_copy) == [64, 128]
    assert set(NEW_FIELDS) <= set(torch.load(path, weights_only=True))  # rewritten in the new format
    # Without a saved config either, it is accepted with a one-line warning.
    state = torch.load(path, weights_only=True)
    torch.save({k: v for k, v in state.items() if k not in NEW_FIELDS}, path)
    (run_copy / RUN_CONFIG).unlink()
    more = compose_train("env=chaser2d", "input=image", *tiny(total_frames=192), "resume=true")
    with caplog.at_level(logging.WARNING, logger="flowrl.run_checkpoint"):
        train_module.train(more, run_copy, progress=False)
    warnings = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert len(warnings) == 1 and "\n" not in warnings[0] and "accepted unchecked" in warnings[0]
    assert curve_steps(run_copy) == [64, 128, 192]


def test_a_run_that_chose_its_network_by_name_still_evaluates_and_resumes(run_copy, compose_train):
    """Run directories from before model files built their network (``model.network``) name it only."""
    config = OmegaConf.load(run_copy / RUN_CONFIG)
    del config.model.network
    OmegaConf.save(config, run_copy / RUN_CONFIG)
    path = run_copy / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    for field in ("identity", "config"):
        state[field] = {k: v for k, v in state[field].items() if not k.startswith("model.network")}
    torch.save(state, path)
    summary = evaluate_run(run_copy, episodes=2, seed=1, policies=["agent"], progress=False)
    assert summary["frames"] == 64
    other = compose_train("env=chaser2d", "input=image", "model=residual", *tiny(total_frames=128), "resume=true")
    with pytest.raises(FlowrlUserError, match="holds another run — model.perception: 'nature' \\(the run\\)"):
        train_module.train(other, run_copy, progress=False)
    cfg = compose_train("env=chaser2d", "input=image", *tiny(total_frames=128), "resume=true")
    train_module.train(cfg, run_copy, progress=False)
    assert curve_steps(run_copy) == [64, 128]
    assert "model.network._target_" in torch.load(path, weights_only=True)["identity"]


def test_flowrl_eval_refuses_a_checkpoint_from_another_input(run_copy, compose_train, tmp_path):
    diff_run = tmp_path / "diff"
    train_module.train(compose_train("env=chaser2d", "input=diff", *tiny()), diff_run, progress=False)
    (diff_run / "checkpoint.pt").write_bytes((run_copy / "checkpoint.pt").read_bytes())
    with pytest.raises(FlowrlUserError, match="input.name: 'image' \\(checkpoint\\) vs 'diff' \\(config\\)"):
        load_run(diff_run)
    # An old-format checkpoint of another input cannot be told apart by its record: its shapes refuse it.
    state = torch.load(diff_run / "checkpoint.pt", weights_only=True)
    torch.save({k: v for k, v in state.items() if k not in NEW_FIELDS}, diff_run / "checkpoint.pt")
    with pytest.raises(FlowrlUserError, match="holds an agent of another architecture"):
        evaluate_run(diff_run, episodes=2, policies=["agent"], progress=False)


@pytest.mark.parametrize("content", [b"", b"garbage", "truncated"])
def test_an_unreadable_checkpoint_on_resume_is_one_line(run_copy, compose_train, content):
    path = run_copy / "checkpoint.pt"
    path.write_bytes(path.read_bytes()[:1000] if content == "truncated" else content)
    cfg = compose_train("env=chaser2d", "input=image", *tiny(total_frames=128), "resume=true")
    with pytest.raises(FlowrlUserError, match="checkpoint.pt is not a readable checkpoint") as error:
        train_module.train(cfg, run_copy, progress=False)
    assert "\n" not in str(error.value) and "weights_only" not in str(error.value)


def test_resume_without_a_checkpoint_refuses_curves_a_checkpoint_must_have_covered(run_copy, compose_train):
    (run_copy / "checkpoint.pt").unlink()  # e.g. a finished run copied from a results folder without its checkpoint
    before = file_hashes(run_copy)
    cfg = compose_train("env=chaser2d", "input=image", *tiny(total_frames=128), "resume=true")
    with pytest.raises(FlowrlUserError, match="curves up to frame 64 but no checkpoint.pt") as error:
        train_module.train(cfg, run_copy, progress=False)
    assert "\n" not in str(error.value)
    assert file_hashes(run_copy) == before  # the curves are not trimmed to frame 0


def test_resume_before_the_first_checkpoint_starts_over(run_copy, compose_train):
    (run_copy / "checkpoint.pt").unlink()  # a run killed before its first checkpoint: less than one interval logged
    cfg = compose_train("env=chaser2d", "input=image", *tiny(total_frames=64, checkpoint_every_frames=128),
                        "resume=true")
    train_module.train(cfg, run_copy, progress=False)
    assert curve_steps(run_copy) == [64]  # one update, logged once: the earlier rows were dropped, not duplicated
