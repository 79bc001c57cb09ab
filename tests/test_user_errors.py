"""User errors are one line naming the key and the fix, with a non-zero exit; real bugs keep their traceback."""

import os
import subprocess
import sys

import pytest
from omegaconf import OmegaConf

from flowrl import demo
from flowrl.config import CONFIG_DIR, check_group_choices
from flowrl.config_check import check_train_config
from flowrl.errors import UserValueError, report_user_errors


@pytest.mark.parametrize("override, message", [
    ("seed=abc", "seed='abc' is not valid: expected an integer; pass e.g. seed=0"),
    ("ppo.lr=abc", "ppo.lr='abc' is not valid: expected a positive number"),
    ("total_frames=1000.5", "total_frames=1000.5 is not valid: expected a positive integer"),
    ("total_frames=0", "total_frames=0 is not valid: expected a positive integer"),
    ("total_frames=-64", "total_frames=-64 is not valid"),
    ("ppo.steps_per_env=0", "ppo.steps_per_env=0 is not valid"),
    ("ppo.minibatches=0", "ppo.minibatches=0 is not valid"),
    ("checkpoint_every_frames=0", "checkpoint_every_frames=0 is not valid"),
    ("eval.episodes=abc", "eval.episodes='abc' is not valid: expected an integer >= 0"),
    ("ppo.gamma=1.5", "ppo.gamma=1.5 is not valid: expected a number in [0, 1]"),
    ("resume=1", "resume=1 is not valid: expected true or false; pass e.g. resume=true"),
])
def test_the_composed_train_config_is_checked_key_by_key(compose_train, override, message):
    with pytest.raises(UserValueError) as error:
        check_train_config(compose_train("env=chaser2d", override))
    assert str(error.value).startswith(message)
    check_train_config(compose_train("env=chaser2d", "input=diff", "debug=cpu"))  # the shipped presets pass


def run_command(module, *args, env=None):
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})


def assert_one_line(out, expected):
    assert out.returncode == 2, out.stderr[-2000:]
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], out.stderr[-2000:]


def test_flowrl_train_refuses_a_bad_value_before_any_directory_exists(tmp_path):
    run_dir = tmp_path / "run"
    out = run_command("flowrl.train", "ppo.steps_per_env=0", f"hydra.run.dir={run_dir}")
    assert_one_line(out, "flowrl-train: error: ppo.steps_per_env=0 is not valid: expected a positive integer")
    assert not run_dir.exists()  # so the corrected launch is not refused as "already holds a run"


def test_every_command_reports_a_user_error_in_one_line(tmp_path, command):
    from flowrl import evaluate, plot
    from flowrl.flow import eval_flow, make_dataset, train_flow

    data, net = tmp_path / "d.h5", tmp_path / "none.pt"
    cases = [
        (evaluate.main, [f"run_dir={tmp_path}", "episodes=abc"],
         "flowrl-eval: error: episodes='abc' is not valid: expected an integer >= 2"),
        (evaluate.main, [f"run_dir={tmp_path}"], f"flowrl-eval: error: {tmp_path} has no .hydra/config.yaml"),
        (make_dataset.main, ["pairs=0", f"out={data}"],
         "flowrl-flow-data: error: pairs=0 is not valid: expected a positive integer"),
        (train_flow.main, ["batch_size=0", f"dataset={data}", f"out_dir={tmp_path / 'flow'}"],
         "flowrl-flow-train: error: batch_size=0 is not valid"),
        (train_flow.main, [f"dataset={data}", f"out_dir={tmp_path / 'flow'}"],
         f"flowrl-flow-train: error: flow dataset {data} does not exist: create it with `flowrl-flow-data"),
        (eval_flow.main, [f"checkpoint={net}", f"dataset={data}", f"out_dir={tmp_path / 'eval'}"],
         f"flowrl-flow-eval: error: flow dataset {data} does not exist"),
        (plot.main, [], "flowrl-plot: error: sweep_dir= is required"),
        (plot.main, [f"sweep_dir={tmp_path}"], f"flowrl-plot: error: no runs under {tmp_path}"),
    ]
    for main, args, expected in cases:
        code, err = command(main, *args)
        assert code == 2 and err.strip().splitlines() == [err.strip()] and expected in err, (args, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no .partial, no output folder left behind


def test_an_unknown_group_choice_is_one_line_listing_the_group_s_options(command):
    from flowrl import evaluate, train
    from flowrl.flow import train_flow

    inputs = sorted(p.stem for p in (CONFIG_DIR / "input").glob("*.yaml"))
    assert {"image", "stack", "diff", "flow", "flow_gt"} <= set(inputs)
    cases = [
        (train.main, ["input=imag"], f"flowrl-train: error: input=imag is not one of flowrl's input options: "
                                     f"{', '.join(inputs)}"),
        (train.main, ["-m", "input=image,fow_gt"], "flowrl-train: error: input=fow_gt is not one of"),
        (train.main, ["env=chaser"], "env=chaser is not one of flowrl's env options: catcher2d, catcher3d, chaser2d,"),
        (train.main, ["+experiment=decisve"], "experiment=decisve is not one of flowrl's experiment options: "),
        (train.main, ["+experiment=[cpu_quick,nope]"], "experiment=nope is not one of"),
        (evaluate.main, ["input=x"], "flowrl-eval: error: input=x is not one of"),
        (train_flow.main, ["schedule=fast"], "flowrl-flow-train: error: schedule=fast is not one of flowrl's "
                                             "schedule options: code, cpu"),
    ]
    for main, args, expected in cases:
        code, err = command(main, *args)
        assert code == 2 and err.strip().splitlines() == [err.strip()] and expected in err, (args, err)


@pytest.mark.parametrize("overrides", [
    ["input=diff", "env=catcher2d"],                 # valid choices
    ["hydra/launcher=joblib"],                       # Hydra's groups have options from its plugins too
    ["input=image,diff", "seed=range(2)"],           # a valid sweep, a range sweep of a value
    ["input=glob(st*)"],                             # a glob: Hydra expands it
    ["input.frame_gap=2", "experiment=null"],        # a value inside a group, a null choice
    ["+experiment=[cpu_quick,cpu_learning]"],         # a list selects several options
    ["input=${oc.env:MY_INPUT}"],                    # an interpolation: Hydra resolves it
    ["~debug", "input=foo", "--cfg", "job"],         # Hydra's flags: the whole line is left to Hydra
    ["hydra.searchpath=[file:///elsewhere]", "input=mine"],  # a user's own options may live there
])
def test_the_choice_check_leaves_alone_what_it_cannot_be_sure_of(overrides):
    check_group_choices(overrides)


def test_hydra_full_error_still_shows_the_traceback(tmp_path, command, monkeypatch):
    from flowrl import evaluate

    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    with pytest.raises(FileNotFoundError, match="has no .hydra/config.yaml"):  # Hydra re-raises it in full
        command(evaluate.main, f"run_dir={tmp_path}")


def test_only_user_errors_are_shortened(capsys):
    @report_user_errors("flowrl-x")
    def fails(error):
        raise error

    with pytest.raises(SystemExit) as exit_info:
        fails(UserValueError("x=1 is bad\nsecond line"))
    assert exit_info.value.code == 2 and capsys.readouterr().err == "flowrl-x: error: x=1 is bad\n"
    wrapped = RuntimeError("Error in call to target 'flowrl.transforms.FlowTransform'")
    wrapped.__cause__ = UserValueError("inner")  # as Hydra's instantiate wraps what the target raised
    with pytest.raises(SystemExit):
        fails(wrapped)
    assert capsys.readouterr().err == "flowrl-x: error: inner\n"
    with pytest.raises(ZeroDivisionError):  # a bug keeps its traceback
        fails(ZeroDivisionError("division by zero"))


def test_demo_refuses_a_negative_step_count(capsys):
    with pytest.raises(SystemExit) as exit_info:
        demo.main(["--steps", "-5"])
    assert exit_info.value.code == 2 and "--steps: must be a positive integer, got -5" in capsys.readouterr().err


def test_a_debug_run_has_its_own_directory():
    from hydra import compose, initialize_config_dir

    from flowrl.config import CONFIG_DIR

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        real = compose("train", overrides=["env=chaser2d", "input=diff"], return_hydra_config=True)
        debug = compose("train", overrides=["env=chaser2d", "input=diff", "debug=cpu"], return_hydra_config=True)
    assert real.hydra.run.dir == "outputs/train/chaser2d-diff-s0"
    assert debug.hydra.run.dir == "outputs/debug/chaser2d-diff-s0"
    assert OmegaConf.select(real, "hydra.output_subdir") is None  # flowrl-train records .hydra/ itself


def test_the_missing_tinyflownet_message_gives_an_override_that_works(compose_train, monkeypatch, tmp_path):
    from flowrl import train as train_module
    from flowrl.errors import find_user_error
    from flowrl.modules.tinyflownet import TinyFlowNet, save_tinyflownet
    from flowrl.transforms import flow as flow_module

    monkeypatch.setattr(flow_module, "CHECKPOINT_DIR", tmp_path / "none shipped")
    with pytest.raises(Exception) as error:  # through Hydra's instantiate, which wraps what FlowTransform raised
        train_module.build_env(compose_train("env=catcher2d", "input=flow"), 1, 0)
    message = str(find_user_error(error.value))
    override = message.split("pass it to flowrl-train as ")[1]
    assert override == "+input.transforms.0.checkpoint=outputs/flow/catcher2d/tinyflownet.pt"
    save_tinyflownet(tmp_path / "net.pt", TinyFlowNet(6), "catcher2d")
    key = override.split("=")[0]
    env = train_module.build_env(compose_train("env=catcher2d", "input=flow", f"{key}={tmp_path / 'net.pt'}"), 1, 0)
    assert env.reset()["flow_image"].shape[-3:] == (5, 84, 84)


def test_every_shipped_preset_passes_the_checks(compose_train):
    from hydra import compose, initialize_config_dir

    from flowrl import config_check
    from flowrl.config import CONFIG_DIR, FLOW_CONFIG_DIR

    for experiment in sorted(p.stem for p in (CONFIG_DIR / "experiment").glob("*.yaml")):
        config_check.check_train_config(compose_train(f"experiment={experiment}"))
    checks = {"eval": (CONFIG_DIR, config_check.check_eval_config, ["run_dir=outputs/train/x"]),
              "flow_data": (FLOW_CONFIG_DIR, config_check.check_flow_data_config, []),
              "flow_train": (FLOW_CONFIG_DIR, config_check.check_flow_train_config, ["schedule=cpu"]),
              "flow_train_code": (FLOW_CONFIG_DIR, config_check.check_flow_train_config, ["schedule=code"]),
              "flow_eval": (FLOW_CONFIG_DIR, config_check.check_flow_eval_config, [])}
    for name, (config_dir, check, overrides) in checks.items():
        with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
            check(compose(name.removesuffix("_code"), overrides=overrides))
