"""A normal install works: the wheel ships every config and data file, commands run from any directory, and users
add config groups of their own through Hydra's search path (README "Your own configs")."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from flowrl.config import CONFIG_DIR, FLOW_CONFIG_DIR, PACKAGE_DIR

ROOT = PACKAGE_DIR.parent
USER_CONF = ROOT / "docs" / "examples" / "my_conf"
"""README's example of a config group defined outside the package: a new ``input`` option."""


def _package_files(*patterns: str) -> set[str]:
    return {str(p.relative_to(ROOT)) for pattern in patterns for p in PACKAGE_DIR.glob(pattern)}


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory) -> set[str]:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(out)], check=True, timeout=300)
    (wheel,) = out.glob("flowrl-*.whl")
    return set(zipfile.ZipFile(wheel).namelist())


def test_wheel_ships_the_configs_nets_and_scenes(wheel_names):
    configs = _package_files("conf/**/*.yaml", "flow/conf/**/*.yaml")
    assert {"flowrl/conf/train.yaml", "flowrl/conf/input/diff.yaml", "flowrl/flow/conf/schedule/cpu.yaml"} <= configs
    data = configs | _package_files("checkpoints/*.pt", "envs/**/*.xml")
    assert data - wheel_names == set()


def _run(*args: str, cwd: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", "import sys; from flowrl.train import main; sys.argv[0] = "
                           "'flowrl-train'; main()", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_train_help_lists_only_the_groups_flowrl_train_accepts(tmp_path):
    groups = _run("--help", cwd=tmp_path).split("== Configuration groups ==")[1].split("== Config ==")[0]
    listed = {line.split(":")[0] for line in groups.splitlines() if ": " in line}
    expected = {p.name for p in CONFIG_DIR.iterdir() if p.is_dir() and p.name != "hydra"}
    assert listed == expected == {"debug", "env", "experiment", "input", "logger", "model"}
    assert (FLOW_CONFIG_DIR / "schedule").is_dir()  # flowrl-flow-train's group lives beside its own configs


def test_user_input_group_through_the_search_path(tmp_path):
    """README's command: a new input option from a directory outside the package, run from another directory."""
    job = _run(f"hydra.searchpath=[file://{USER_CONF}]", "input=diff_stack", "--cfg", "job", cwd=tmp_path)
    assert "name: diff_stack" in job and "flowrl.transforms.FrameStackTransform" in job


def test_user_input_builds_the_env_and_agent_it_describes():
    import torch

    from flowrl.train import build_agent, build_env

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=[f"hydra.searchpath=[file://{USER_CONF}]", "input=diff_stack"])
    env = build_env(cfg, 2, 0)
    try:
        td = env.reset()
        # [cur, prev - cur] and [cur, prev], both with cur / 255 first
        torch.testing.assert_close(td["pixels_diff"][:, :3], td["pixels"].float() / 255)
        torch.testing.assert_close(td["pixels_stack"][:, :3], td["pixels"].float() / 255)
        conv = next(m for m in build_agent(cfg, env).critic.modules() if isinstance(m, torch.nn.Conv2d))
        assert conv.in_channels == 12  # the CNN reads both inputs: 6 + 6 channels
    finally:
        env.close()
