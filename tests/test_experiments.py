"""The paper-figure experiments: each flowrl/conf/experiment/<figure>.yaml composes into the multirun its header documents,
the runs match what flowrl-plot draws for that figure, the launchers compose, and a tiny real sweep plots."""

import csv
import functools
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.types import RunMode

from flowrl.analysis.plan import load_plan
from flowrl.analysis.values import check_run
from flowrl.config import CONFIG_DIR
from flowrl.plot import plot_sweep
from flowrl.plotting.figures import FIGURES, condition_label
from flowrl.plotting.runs import read_config
from flowrl.run_checkpoint import write_run_config

# Runs per figure as the headers state them: tasks x conditions x seeds over all of the figure's commands.
EXPECTED_RUNS = {"fig3_standard": 3 * 4 * 8, "fig5_dynamic": 4 * 7 * 3, "fig6_speed": 4 * 7 * 3,
                 "figS4_motion_repr": 4 * 5 * 3, "fig7_scratch": 6 * 4 * 3, "cpu_repro": 2 * 5 * 3,
                 "decisive_pilot": 1 * 3 * 1, "decisive_pilot_fast": 1 * 3 * 1,
                 "decisive": 1 * 4 * 5 + 1 * 2 * 5 + 1 * 1 * 5}
SINGLE_RUN_PRESETS = {"cpu_quick", "cpu_learning"}
"""Experiment configs that are one run's settings, not a figure's sweep."""


def header_commands(figure: str) -> list[list[str]]:
    """The overrides of each plain ``flowrl-train -m experiment=<figure> ...`` command in the config's header
    (the launcher variants run the same jobs elsewhere and are left out)."""
    commands = []
    for line in (CONFIG_DIR / "experiment" / f"{figure}.yaml").read_text().splitlines():
        if not line.startswith("#"):
            break
        text = line.lstrip("#").split("#")[0].strip()
        if not text.startswith("flowrl-train"):
            continue
        words = shlex.split(text)
        if words[:3] == ["flowrl-train", "-m", f"experiment={figure}"] and not any("launcher" in w for w in words):
            commands.append(words[3:])
    return commands


def sweep_jobs(cfg, command: list[str]) -> list[list[str]]:
    """The jobs Hydra's basic sweeper launches for ``cfg``'s sweeper params plus ``command`` (its own code)."""
    params = [f"{key}={value}" for key, value in cfg.hydra.sweeper.params.items()] + command
    overrides = OverridesParser.create().parse_overrides(params)
    return [job for batch in BasicSweeper.split_arguments(overrides, None) for job in batch]


@functools.cache
def figure_jobs(figure: str) -> tuple:
    """Every job of ``figure`` (all its header commands) composed, seeds beyond the first filled in by value."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        jobs = []
        for command in header_commands(figure):
            # The base config, as Hydra composes it before sweeping: without the command's own sweeps
            fixed = [o.input_line for o in OverridesParser.create().parse_overrides(command)
                     if not o.is_sweep_override()]
            cfg = compose("train", overrides=[f"experiment={figure}", *fixed], return_hydra_config=True)
            assert cfg.hydra.mode == RunMode.MULTIRUN
            assert cfg.hydra.sweep.dir == f"multirun/{figure}"
            by_condition = {}
            for job in sweep_jobs(cfg, command):
                condition = tuple(o for o in job if not o.startswith("seed="))
                seed = int(next(o for o in job if o.startswith("seed=")).split("=")[1])
                by_condition.setdefault(condition, []).append(seed)
            for condition, seeds in by_condition.items():
                job_cfg = compose("train", overrides=[f"experiment={figure}", *condition, f"seed={seeds[0]}"])
                for seed in seeds:  # the seed only enters the config as itself and through run_name
                    job_cfg.seed = seed
                    jobs.append((job_cfg.env.name, job_cfg.input.name, job_cfg.model.perception,
                                 job_cfg.env.kwargs.get("target_velocity"), job_cfg.env.frame_gap, seed,
                                 job_cfg.run_name))
    return tuple(jobs)


@pytest.fixture(scope="module", params=sorted(EXPECTED_RUNS))
def figure(request):
    return request.param, figure_jobs(request.param)


def test_every_figure_config_has_a_plot_layout_and_back():
    sweeps = {p.stem for p in (CONFIG_DIR / "experiment").glob("*.yaml")} - SINGLE_RUN_PRESETS
    assert set(EXPECTED_RUNS) == set(FIGURES) == sweeps


def test_figure_sweeps_the_documented_number_of_runs_into_distinct_dirs(figure):
    name, jobs = figure
    assert len(jobs) == EXPECTED_RUNS[name]
    assert len({job[-1] for job in jobs}) == len(jobs)  # run_name is the sweep subdir: no two runs share one


def test_figure_runs_are_the_conditions_its_plot_expects(figure):
    name, jobs = figure
    spec = FIGURES[name]
    assert {job[0] for job in jobs} == set(spec.tasks)
    assert {(job[1], job[2]) for job in jobs} == set(spec.conditions)
    per_condition = {}
    for task, inp, model, speed, _, seed, _ in jobs:
        per_condition.setdefault((task, inp, model, speed), set()).add(seed)
    assert len({frozenset(seeds) for seeds in per_condition.values()}) == 1  # every condition has the same seeds


def test_fig6_speeds_and_the_slow_speed_frame_gap():
    jobs = figure_jobs("fig6_speed")
    gaps = {(speed, gap) for _, _, _, speed, gap, _, _ in jobs}
    assert gaps == {(0.25, 2), (0.5, 1), (0.75, 1), (1.0, 1)}  # supplement: two steps back at speed 0.25


def test_fig6_frame_gap_reaches_the_motion_inputs(compose_train):
    cfg = compose_train("experiment=fig6_speed", "env.kwargs.target_velocity=0.25", "env.frame_gap=2",
                        "input=diff")
    assert cfg.input.transforms[0].frame_gap == 2
    assert cfg.env.name == "catcher2d" and cfg.env.kwargs.target_velocity == 0.25


@pytest.mark.parametrize("figure_name", ["fig5_dynamic", "fig6_speed", "decisive"])
def test_lstm_figures_train_the_lstm_with_the_authors_value_loss(figure_name):
    """input=lstm gets the authors' all-pairs value loss (the paper's curve), lstm_per_sample the corrected one,
    every feed-forward input the per-sample loss; outside the figures input=lstm is per-sample."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        losses = {inp: compose("train", overrides=[f"experiment={figure_name}", f"input={inp}"]).ppo.value_loss
                  for inp in ("lstm", "lstm_per_sample", "image", "flow")}
        plain = compose("train", overrides=["input=lstm"])
    assert losses == {"lstm": "all_pairs", "lstm_per_sample": "per_sample", "image": "per_sample",
                      "flow": "per_sample"}
    assert plain.ppo.value_loss == "per_sample" and plain.input.agent.lstm
    spec = FIGURES[figure_name]  # flowrl-plot tells the two LSTM rows apart
    assert condition_label(spec, "lstm", "nature", False) != condition_label(spec, "lstm_per_sample", "nature", False)


def test_standard_figure_seeds_as_the_paper():
    assert {job[5] for job in figure_jobs("fig3_standard")} == set(range(8))  # §4.1: 8 models per condition


DECISIVE_PLAN = Path(__file__).parents[1] / "docs" / "results" / "decisive" / "plan.yaml"
PILOT_SEEDS = {0, 1}


def test_decisive_sweep_is_what_its_preregistered_plan_tests(tmp_path):
    """Every run of experiment=decisive, its config saved as flowrl-train saves it, passes flowrl-compare's check
    of the plan's setting and seeds (none a pilot seed); the plan tests only inputs the sweep runs, each LSTM with
    its value loss, and the main command runs seed by seed, so an early stop leaves whole seeds."""
    plan = load_plan(DECISIVE_PLAN)
    assert not PILOT_SEEDS & set(plan.seeds)
    jobs = figure_jobs("decisive")
    assert {job[5] for job in jobs} == set(plan.seeds)
    assert set(plan.inputs()) == {job[1] for job in jobs}
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        for inp in sorted({job[1] for job in jobs}):
            job_cfg = compose("train", overrides=["experiment=decisive", f"input={inp}", f"seed={plan.seeds[0]}"])
            write_run_config(tmp_path / inp, job_cfg)
            assert check_run(read_config(tmp_path / inp), plan, inp) == (inp, plan.seeds[0])
            assert job_cfg.ppo.value_loss == ("all_pairs" if inp == "lstm" else "per_sample")
        cfg = compose("train", overrides=["experiment=decisive"], return_hydra_config=True)
    main = [dict(o.split("=") for o in job) for job in sweep_jobs(cfg, [])]
    assert [int(job["seed"]) for job in main] == [seed for seed in plan.seeds for _ in range(4)]
    assert [job["input"] for job in main[:4]] == ["image", "stack", "diff", "flow_gt"]


def test_joblib_launcher_composes():
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=["experiment=fig5_dynamic", "hydra/launcher=joblib",
                                          "hydra.launcher.n_jobs=2"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == 2


def test_slurm_launcher_is_sized_for_a_full_run(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=["experiment=fig7_scratch", "hydra/launcher=slurm",
                                          "hydra.launcher.partition=gpu"], return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher") and launcher.partition == "gpu"
    assert launcher.timeout_min == 48 * 60 and launcher.cpus_per_task == 2 and launcher.max_num_timeout > 0
    assert list(launcher.setup) == ["export MUJOCO_GL=egl"]
    assert cfg.resume  # a job requeued after its time limit continues from its checkpoint


def read_csv(path):
    with open(path, newline="") as f:
        return [(float(s), float(v)) for s, v in csv.reader(f)]


def test_tiny_joblib_sweep_trains_and_plots(tmp_path):
    """Two real 256-frame runs launched in parallel by the joblib launcher, then flowrl-plot on their directory."""
    sweep = tmp_path / "sweep"
    command = ["-m", "experiment=fig5_dynamic", "env=chaser2d", "input=image,diff", "seed=0", "debug=cpu",
               "ppo.num_envs=1", "ppo.steps_per_env=256", "total_frames=256", "eval.episodes=0",
               "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}"]
    # flowrl.train imported as a module (as the flowrl-train script does), so joblib can pickle the task
    out = subprocess.run([sys.executable, "-c", "from flowrl.train import main; main()", *command],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert sorted(p.name for p in sweep.iterdir()) == ["chaser2d-diff-s0", "chaser2d-image-s0", "multirun.yaml"]
    scores = {inp: read_csv(sweep / f"chaser2d-{inp}-s0" / "logs" / "scalars" / "train" / "score.csv")
              for inp in ("image", "diff")}
    assert all(rows and rows[-1][0] == 256 for rows in scores.values())  # one episode ended at step 250
    markdown = plot_sweep(sweep, out=tmp_path / "plots", final_window=0.0)[-1].read_text()
    row = next(line for line in markdown.splitlines() if line.startswith("| 2D Chaser"))
    assert row == (f"| 2D Chaser | {scores['image'][-1][1]:.2f} (1) | {scores['diff'][-1][1]:.2f} (1) | 256 |")


def test_cpu_learning_preset_is_the_readme_evidence_run(compose_train, tmp_path):
    """The preset's env is Chaser2d at 0.25 m/s, two steps between frames, and it reaches the env as such."""
    cfg = compose_train("experiment=cpu_learning")
    assert (cfg.env.name, cfg.input.name, cfg.run_name) == ("chaser2d", "diff", "chaser2d-diff-v0.25-s0")
    from flowrl.train import build_env

    env = build_env(cfg, 1, 0)
    assert env.base_env.target_velocity == 0.25 and env.base_env.frame_gap == 2
