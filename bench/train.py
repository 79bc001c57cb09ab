"""End-to-end PPO training frames/s from pixels on Chaser2d: flowrl-train against stable-baselines3 PPO.

Both sides train the same task with the same batch layout and PPO settings, SB3's read from the composed config's
``ppo`` (``sb3_ppo_kwargs``; the authors': 8 envs x 128 steps, minibatch 256, 2 epochs, lr 1e-4, clip 0.2 with
value clip 0.2, no entropy term, vf weight 0.5, grad-norm 0.5, gamma 0.99, lambda 0.95, CPU) and render the same
frames the same way:

* ``base``: flowrl as ``flowrl-train env=chaser2d input=image`` runs it: ``flowrl.train.train`` on the composed
  ``train`` config with its defaults (``model.precision=auto``, ``ppo.values_from_rollout=true``; only evaluation,
  checkpoints and the logger are switched off or to CSV), and ``LP_NUM_THREADS`` set from ``gl_threads`` as
  ``flowrl-train``'s ``main()`` sets it (``train()`` alone does not, so this script puts it in the run's
  environment). One batched env of 8 instances in this process, TorchRL's Collector, GAE and ClipPPOLoss.
* ``sb3``: stable-baselines3 ``PPO("MultiInputPolicy")`` on 8 ``gymnasium.make("flowrl/Chaser2d-v0")`` with the
  env keyword arguments of the same composed config (``env.frame_gap``, ``env.kwargs``, ``input.env_kwargs``) and
  the same ``LP_NUM_THREADS``, in a ``DummyVecEnv`` (one process, like flowrl's batched env) behind ``VecNormalize``
  of the state and the reward (flowrl's StateNorm and ReturnScaling). SB3's ``CnnPolicy`` needs a Box image
  observation; ``MultiInputPolicy`` runs the same ``NatureCNN`` on the pixels and concatenates the state. Its nets
  are sized like flowrl's (``cnn_output_dim=64``, one 64-unit tanh layer per head), so both sides do the same
  convolutions.

Variants (``--variants``; what each runs: ``VARIANTS``) change one thing each, in the run's subprocess only: flowrl
config overrides (``code_path`` is the pre-speed-up path: ``model.precision=float32 ppo.values_from_rollout=false
gl_threads=null``; ``float32``, ``critic_gae`` and ``gl_default`` undo one speed-up each), other builders of the
task's instances, given to ``train(make_base_env=...)`` (``low_poly``, ``parallel_env``) and SB3 setups
(``sb3_gl_default``, ``sb3_default``, ``sb3_cnn``, ``sb3_subproc``). Each flowrl row is compared with the SB3 run
that renders like it (``SB3_OPPONENT``) and with ``base``. The trunk's single-image path and minibatches without
``next`` have no switch, so ``code_path`` keeps them: base / code_path is what the configurable speed-ups buy.

Frames/s exclude start-up: every run is a fresh subprocess, each PPO iteration (collect 1024 frames, advantages, 2
epochs of updates, logging) is time-stamped as it ends (flowrl: ``train(on_iteration=...)``; SB3: a callback), and
the rate is taken from the end of the first iteration to the end of the last. Runs are interleaved repeat by repeat
(base, sb3, variants, then the next repeat) and ratios are taken within a repeat, so a shared, noisy machine affects
both sides of a ratio alike; the table shows median [min-max] over repeats. Timings are reported, never asserted.
``--profile`` runs trainings under cProfile and splits the time into env step (physics, render, TorchRL overhead),
policy inference during collection, GAE (its critic passes and its recursion), loss forward, backward, optimiser and
the rest.

Run: ``MUJOCO_GL=egl python bench/train.py [--frames 5120] [--repeats 3] [--threads 1 2] [--variants ...]
[--profile] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import datetime
import importlib.metadata
import inspect
import json
import math
import os
import platform
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when this file is not run as a script
from _common import Stamps, git_sha, positive_int, write_json  # noqa: E402

DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "train.json"
TASK, GYM_ID = "chaser2d", "flowrl/Chaser2d-v0"
TARGET_RATIO = 1.5
SB3_MATCHED_NETS = dict(net_arch=dict(pi=[64], vf=[64]), features_extractor_kwargs=dict(cnn_output_dim=64))
FLOWRL_OVERRIDES = [f"env={TASK}", "input=image", "eval.episodes=0", "logger=csv",
                    "checkpoint_every_frames=100000000"]  # one checkpoint, at the end (after the last time stamp)
CODE_PATH = ("model.precision=float32", "ppo.values_from_rollout=false", "gl_threads=null")
"""The pre-speed-up path, by config only: the code's float32 CNN, GAE re-running the critic, Mesa's GL threads."""


class Variant(NamedTuple):
    system: str  # "flowrl" or "sb3"
    description: str
    overrides: tuple[str, ...] = ()  # on top of FLOWRL_OVERRIDES; for SB3 they set its env kwargs and gl_threads
    builders: tuple[str, ...] = ()  # how the task's instances are built (BUILDERS), flowrl only


VARIANTS = {
    "base": Variant("flowrl", "flowrl as `flowrl-train env=chaser2d input=image` runs it: config defaults "
                    "(model.precision=auto: bf16 CNN where the CPU has native bf16; ppo.values_from_rollout=true; "
                    "single-image trunk path and minibatches without 'next', always on) and LP_NUM_THREADS from "
                    "gl_threads (0: Mesa llvmpipe rasterises in the calling thread)"),
    "code_path": Variant("flowrl", "the pre-speed-up path by config: " + " ".join(CODE_PATH) + " (float32 CNN, GAE "
                         "re-runs the critic on the rollout and 'next', LP_NUM_THREADS unset); the always-on "
                         "trunk and minibatch changes stay", CODE_PATH),
    "float32": Variant("flowrl", "base with model.precision=float32 (the code's CNN arithmetic)",
                       ("model.precision=float32",)),
    "critic_gae": Variant("flowrl", "base with ppo.values_from_rollout=false (GAE's two critic passes)",
                          ("ppo.values_from_rollout=false",)),
    "gl_default": Variant("flowrl", "base with gl_threads=null (LP_NUM_THREADS unset: Mesa's worker threads)",
                          ("gl_threads=null",)),
    "parallel_env": Variant("flowrl", "base with the 8 instances as ParallelEnv(2) of 4-instance batched envs (two "
                            "rendering processes; the transforms stay on the outer env)", builders=("parallel_env",)),
    "low_poly": Variant("flowrl", "base with MuJoCo built-in meshes at 12 slices x 8 stacks instead of 28 x 16 "
                        "(changes ~20% of the pixels, mostly by a few levels: an image change, not a free "
                        "speed-up; its sb3 opponent keeps 28 x 16)", builders=("low_poly",)),
    "sb3": Variant("sb3", "SB3 MultiInputPolicy, nets sized like flowrl's, DummyVecEnv, rendering like base (same "
                   "gymnasium registration, env kwargs and LP_NUM_THREADS)"),
    "sb3_gl_default": Variant("sb3", "sb3 with gl_threads=null (LP_NUM_THREADS unset; the opponent of code_path and "
                              "gl_default)", ("gl_threads=null",)),
    "sb3_default": Variant("sb3", "sb3 with SB3's default nets (cnn_output_dim 256, [64, 64] heads)"),
    "sb3_cnn": Variant("sb3", "SB3 CnnPolicy (SB3 defaults) on the pixels alone (state dropped), rendering as sb3"),
    "sb3_subproc": Variant("sb3", "sb3 with SubprocVecEnv (one process per env; the opponent of parallel_env)"),
}
BUILDERS = ("parallel_env", "low_poly")
PARALLEL_WORKERS = 2
LOW_POLY = (12, 8)
"""(numslices, numstacks) of the low_poly variant; MuJoCo's defaults are (28, 16)."""
SB3_OPPONENT = {"code_path": "sb3_gl_default", "gl_default": "sb3_gl_default", "parallel_env": "sb3_subproc"}
"""The SB3 run a flowrl variant is compared with (same rendering settings, same process layout); default sb3."""
SB3_MATCHED = ("sb3", "sb3_gl_default", "sb3_subproc")
"""SB3 variants whose nets are sized like flowrl's (SB3_MATCHED_NETS)."""


def compose_train_config(overrides=()):
    """flowrl's ``train`` config composed as ``flowrl-train`` composes it, with FLOWRL_OVERRIDES + ``overrides``."""
    from hydra import compose, initialize_config_dir

    import flowrl.config

    with initialize_config_dir(config_dir=str(flowrl.config.CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=[*FLOWRL_OVERRIDES, *overrides])


def gl_environment(cfg) -> dict[str, str]:
    """The LP_NUM_THREADS that ``flowrl-train``'s main() sets from ``gl_threads`` (none where it is null)."""
    return {} if cfg.gl_threads is None else {"LP_NUM_THREADS": str(cfg.gl_threads)}


def frames_per_batch(ppo) -> int:
    """Frames one PPO iteration collects under the config's ``ppo`` (8 envs x 128 steps = 1024 by default)."""
    return ppo.num_envs * ppo.steps_per_env


def sb3_ppo_kwargs(ppo) -> dict:
    """SB3 ``PPO``'s settings for flowrl's ``cfg.ppo``: the same rollout, minibatches, epochs, optimiser, clips."""
    return dict(n_steps=ppo.steps_per_env, batch_size=frames_per_batch(ppo) // ppo.minibatches,
                n_epochs=ppo.epochs, learning_rate=ppo.lr, clip_range=ppo.clip_epsilon, clip_range_vf=ppo.clip_value,
                ent_coef=0.0,  # flowrl's loss has no entropy term (flowrl.ppo_loss)
                # The code's vf_coef (0.5), as this benchmark has always given SB3: flowrl's critic_coeff is it times
                # the code's 1/2 on the squared error. SB3's loss has no 1/2, so its value term weighs twice
                # flowrl's; the work per update, which is what is timed, is the same.
                vf_coef=2 * ppo.critic_coeff,
                max_grad_norm=ppo.max_grad_norm, gamma=ppo.gamma, gae_lambda=ppo.lmbda, device="cpu", verbose=0)


# ====================================================================== builders of the task's instances
def _low_poly_builder(report: dict):
    """A ``make_env`` whose Chaser2d has coarser built-in geom meshes: MuJoCo tessellates spheres, capsules and
    cylinders from the model's ``vis.quality`` when a renderer is made, so the model is changed as it is loaded
    (``FlowMujocoEnv``'s ``_load_model`` hook, for task subclasses), before the env makes its renderers."""
    import mujoco

    from flowrl.envs.chaser2d import Chaser2dEnv

    report["low_poly_models"] = 0  # checked after the run: a builder that was never called would measure base
    xml = Path(inspect.getfile(Chaser2dEnv)).with_name(Chaser2dEnv.XML)  # the task's MJCF, beside its module

    class LowPolyChaser2dEnv(Chaser2dEnv):
        def _load_model(self) -> mujoco.MjModel:
            model = mujoco.MjModel.from_xml_path(str(xml))
            model.vis.quality.numslices, model.vis.quality.numstacks = LOW_POLY
            report["low_poly_models"] += 1
            return model

    def make_low_poly_env(task, num_envs=1, seed=None, device="cpu", **task_kwargs):
        if task != TASK:
            raise ValueError(f"low_poly builds {TASK} only, not {task!r}")
        return LowPolyChaser2dEnv(num_envs=num_envs, seed=seed, device=device, **task_kwargs)

    return make_low_poly_env


def _parallel_builder(make_env, threads: int):
    """A ``make_env`` that builds the instances as ParallelEnv(2) of half-size batched ``make_env`` envs: two
    processes render at once."""
    import functools

    from torchrl.envs import ParallelEnv

    def make_parallel_env(task, num_envs=1, seed=None, device="cpu", **task_kwargs):
        workers = PARALLEL_WORKERS if num_envs % PARALLEL_WORKERS == 0 else 1
        per_worker = num_envs // workers
        # Worker w runs instances seed + w * per_worker + i: the seeds of the one-process env, in the same order.
        # The workers inherit this process's environment, LP_NUM_THREADS included.
        return ParallelEnv(workers, functools.partial(make_env, task, num_envs=per_worker, device=device,
                                                      **task_kwargs),
                           create_env_kwargs=[{"seed": seed + w * per_worker} for w in range(workers)],
                           mp_start_method="spawn", num_threads=threads)

    return make_parallel_env


def instance_builder(names, report: dict, threads: int = 1):
    """The ``make_base_env`` for ``flowrl.train.train`` that the builders ``names`` make (``make_env`` for none)."""
    from flowrl.envs import make_env

    unknown = [name for name in names if name not in BUILDERS]
    if unknown:
        raise ValueError(f"unknown builder(s) {unknown}; expected some of {list(BUILDERS)}")
    builder = _low_poly_builder(report) if "low_poly" in names else make_env
    return _parallel_builder(builder, threads) if "parallel_env" in names else builder


# ====================================================================== in the subprocess: one training run
def _check_gl_environment(cfg) -> None:
    """The run's LP_NUM_THREADS must be the one its config asks for (spawn() sets it; Mesa reads it once)."""
    expected = gl_environment(cfg).get("LP_NUM_THREADS")
    if os.environ.get("LP_NUM_THREADS") != expected:
        raise RuntimeError(f"LP_NUM_THREADS is {os.environ.get('LP_NUM_THREADS')!r} but gl_threads asks for "
                           f"{expected!r}; start runs through spawn()")


def run_flowrl(variant: str, frames: int, threads: int, seed: int, profiler: cProfile.Profile | None) -> dict:
    import torch

    import flowrl.train as flowrl_train
    from flowrl.modules.trunk import resolve_precision

    torch.set_num_threads(threads)
    report: dict = {}
    make_base_env = instance_builder(VARIANTS[variant].builders, report, threads=threads)
    stamps = Stamps()
    cfg = compose_train_config([*VARIANTS[variant].overrides, f"total_frames={frames}", f"seed={seed}",
                                f"threads={threads}"])
    _check_gl_environment(cfg)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as out_dir, _profiling(profiler):
        # train() calls on_iteration once per PPO iteration, once its metrics are logged
        metrics = flowrl_train.train(cfg, out_dir, progress=False, on_iteration=lambda frames, metrics: stamps.stamp(),
                                     make_base_env=make_base_env)
    if report.get("low_poly_models") == 0:
        raise RuntimeError(f"low_poly changed nothing: no low-poly {TASK} model was loaded, so the run would "
                           "measure base under another name")
    return {**stamps.summary(started, frames_per_batch(cfg.ppo)), "wall_s": time.perf_counter() - started, **report,
            "precision": resolve_precision(cfg.model.precision, cfg.device),
            "values_from_rollout": bool(cfg.ppo.values_from_rollout),
            "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"), "final_metrics": metrics}


def run_sb3(variant: str, frames: int, threads: int, seed: int, profiler: cProfile.Profile | None) -> dict:
    import gymnasium
    import torch
    from omegaconf import OmegaConf
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    from flowrl.envs.gymnasium_adapter import gymnasium_id  # (importing it registers flowrl/<Task>-v0)

    torch.set_num_threads(threads)
    cfg = compose_train_config(VARIANTS[variant].overrides)
    _check_gl_environment(cfg)
    if gymnasium_id(cfg.env.name) != GYM_ID:
        raise RuntimeError(f"the composed config trains {cfg.env.name!r}, not {GYM_ID}")
    # The keyword arguments flowrl.train.build_env gives make_env, so both sides build the same task
    env_kwargs = {"frame_gap": cfg.env.frame_gap, **OmegaConf.to_container(cfg.env.kwargs, resolve=True),
                  **OmegaConf.to_container(cfg.input.env_kwargs, resolve=True)}
    stamps = Stamps()

    class StampIterations(BaseCallback):
        """An iteration ends where the next rollout starts (SB3 trains right before it) or where learning ends."""

        def __init__(self):
            super().__init__()
            self.rollouts = 0

        def _on_rollout_start(self) -> None:
            self.rollouts += 1
            if self.rollouts > 1:
                stamps.stamp()

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            stamps.stamp()

    pixels_only = variant == "sb3_cnn"

    def make(i: int):
        def thunk():
            import flowrl.envs.gymnasium_adapter  # noqa: F401  (again: SubprocVecEnv workers are fresh interpreters)

            env = gymnasium.make(GYM_ID, seed=seed + i, **env_kwargs)  # instance i seeded seed + i, as flowrl's
            return gymnasium.wrappers.TransformObservation(env, lambda o: o["pixels"], env.observation_space["pixels"]) \
                if pixels_only else env
        return thunk

    vec_class = SubprocVecEnv if variant == "sb3_subproc" else DummyVecEnv
    started = time.perf_counter()
    venv = vec_class([make(i) for i in range(cfg.ppo.num_envs)])
    # flowrl's StateNormTransform and ReturnScalingTransform, as the config switches them
    venv = VecNormalize(venv, norm_obs=cfg.ppo.normalize_state and not pixels_only, norm_reward=cfg.ppo.scale_reward,
                        norm_obs_keys=None if pixels_only else ["state"], clip_obs=10.0, clip_reward=10.0,
                        gamma=cfg.ppo.gamma)
    policy = "CnnPolicy" if pixels_only else "MultiInputPolicy"
    policy_kwargs = SB3_MATCHED_NETS if variant in SB3_MATCHED else None
    model = PPO(policy, venv, seed=seed, policy_kwargs=policy_kwargs, **sb3_ppo_kwargs(cfg.ppo))
    try:
        with _profiling(profiler):
            model.learn(total_timesteps=frames, callback=StampIterations())
    finally:
        venv.close()
    params = sum(p.numel() for p in model.policy.parameters())
    return {**stamps.summary(started, frames_per_batch(cfg.ppo)), "wall_s": time.perf_counter() - started,
            "parameters": params, "env_kwargs": env_kwargs, "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS")}


@contextlib.contextmanager
def _profiling(profiler: cProfile.Profile | None):
    if profiler is None:
        yield
        return
    profiler.enable()
    try:
        yield
    finally:
        profiler.disable()


def child_main(spec: dict) -> dict:
    system = VARIANTS[spec["variant"]].system
    profiler = cProfile.Profile() if spec.get("profile") else None
    run = run_flowrl if system == "flowrl" else run_sb3
    result = run(spec["variant"], spec["frames"], spec["threads"], spec["seed"], profiler)
    if profiler is not None:
        result["profile"] = profile_buckets(profiler, system) | {"top_own_time": top_own_time(profiler)}
    return result


# ====================================================================== profile summaries
def _key(function) -> tuple[str, int, str]:
    """The pstats key of a Python function (decorators unwrapped)."""
    code = inspect.unwrap(function).__code__
    return code.co_filename, code.co_firstlineno, code.co_name


def _cumulative(stats: dict, function) -> float:
    entry = stats.get(_key(function))
    return 0.0 if entry is None else entry[3]


RENDER_FILES = ("mujoco_gl.py", "raster.py", "raster_flow.py")
"""flowrl.render's renderer modules (MuJoCo's OpenGL path and, where a task has it, the OpenGL-free 2D one)."""


def _render_time(stats: dict) -> float:
    """Inclusive time in the renderer modules, counted where the env calls into them (calls between their own
    functions are nested, so not counted twice), whichever renderer the env uses."""
    return sum(ct for (file, _, _), (*_, callers) in stats.items() if Path(file).name in RENDER_FILES
               for (caller_file, _, _), (_, _, _, ct) in callers.items()
               if Path(caller_file).name not in RENDER_FILES)


def profile_buckets(profiler: cProfile.Profile, system: str) -> dict:
    """Splits the profiled run into the costs it reports; inclusive times, nested ones subtracted."""
    import torch

    stats = pstats.Stats(profiler).stats
    cum = lambda f: _cumulative(stats, f)  # noqa: E731
    backward = cum(torch.Tensor.backward)
    if system == "flowrl":
        import flowrl.train as flowrl_train
        from torchrl.collectors import Collector
        from torchrl.envs import EnvBase
        from torchrl.objectives.value import GAE

        from flowrl.envs.chaser2d import Chaser2dEnv
        from flowrl.ppo_loss import CodeClipPPOLoss
        from flowrl.rollout_gae import RolloutValueGAE

        total = cum(flowrl_train.train)
        env = cum(EnvBase.step_and_maybe_reset)
        render = _render_time(stats)
        physics = cum(Chaser2dEnv._advance) + cum(Chaser2dEnv._initialize_episode) + cum(Chaser2dEnv._observations)
        rollout = cum(Collector.rollout)
        # GAE: RolloutValueGAE (values_from_rollout) runs the critic on the 'next' rows no row holds, then GAE's
        # recursion without a value network; make_gae's GAE runs the critic over the rollout and 'next' itself.
        recursion = sum(v[3] for k, v in stats.items()
                        if k[2] in ("vec_generalized_advantage_estimate", "generalized_advantage_estimate"))
        rollout_gae = cum(RolloutValueGAE.__call__)
        if rollout_gae > 0:
            gae, critic_name = rollout_gae, "GAE: critic on the episode-end and last-step rows of 'next'"
            policy_name = "policy + value head during collection (+ collector bookkeeping)"
        else:
            gae, critic_name = cum(GAE.forward), "GAE: two critic passes (rollout and 'next')"
            policy_name = "policy inference during collection (+ collector bookkeeping)"
        loss_fwd = cum(CodeClipPPOLoss.forward)
        optimizer = cum(torch.optim.Adam.step) + cum(torch.nn.utils.clip_grad_norm_) + cum(
            torch.optim.Optimizer.zero_grad)
        minibatch = cum(flowrl_train.minibatches)
        buckets = {"env: render": render, "env: physics + task logic": physics,
                   "env: TorchRL/tensordict overhead (transforms, specs, base _step/_output glue)":
                       env - render - physics,
                   policy_name: rollout - env, critic_name: gae - recursion, "GAE: advantage recursion": recursion,
                   "loss forward": loss_fwd, "backward": backward,
                   "optimiser (Adam, grad clip, zero_grad)": optimizer, "minibatch gather (without 'next')": minibatch}
    else:
        from stable_baselines3 import PPO
        from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
        from stable_baselines3.common.vec_env import VecEnv, VecNormalize

        from flowrl.envs.chaser2d import Chaser2dEnv

        total = cum(OnPolicyAlgorithm.learn)
        step = cum(VecEnv.step)
        # learn() starts with a reset of the 8 envs, outside the rollouts; it renders their first frames (and makes
        # what their renderers make on first use), so it belongs to the env buckets, not to "other"
        env = step + cum(VecNormalize.reset)
        render = _render_time(stats)
        physics = cum(Chaser2dEnv._advance) + cum(Chaser2dEnv._initialize_episode) + cum(Chaser2dEnv._observations)
        rollout = cum(OnPolicyAlgorithm.collect_rollouts)
        train = cum(PPO.train)
        optimizer = cum(torch.optim.Adam.step) + cum(torch.nn.utils.clip_grad_norm_) + cum(
            torch.optim.Optimizer.zero_grad)
        buckets = {"env: render": render, "env: physics + task logic": physics,
                   "env: gymnasium/VecEnv/TorchRL overhead (steps and the first reset)": env - render - physics,
                   "policy inference during collection (+ buffer, GAE)": rollout - step,
                   "train: forward, loss and minibatches": train - backward - optimizer, "backward": backward,
                   "optimiser (Adam, grad clip, zero_grad)": optimizer}
    buckets["logging, setup and other"] = total - sum(buckets.values())
    return {"total_s": total, "buckets_s": buckets}


def top_own_time(profiler: cProfile.Profile, top: int = 15) -> list[dict]:
    stats = pstats.Stats(profiler).stats
    total = sum(v[2] for v in stats.values())
    ranked = sorted(stats.items(), key=lambda item: item[1][2], reverse=True)[:top]
    return [{"function": name if file == "~" else f"{Path(file).name}:{line}({name})", "calls": calls,
             "own_s": own, "own_share": own / total} for (file, line, name), (_, calls, own, _, _) in ranked]


# ====================================================================== in the parent: orchestration
def spawn(spec: dict, timeout: float) -> dict:
    """Runs one measurement in a fresh interpreter (clean GL, threads and allocator state); returns its JSON."""
    # LP_NUM_THREADS as the variant's config says (flowrl-train's main() sets it from gl_threads), never the
    # caller's: Mesa reads it once, when the first GL context is made, so it goes into the new process's environment.
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    env |= gl_environment(compose_train_config(VARIANTS[spec["variant"]].overrides))
    load = os.getloadavg()[0]
    proc = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)], capture_output=True, text=True,
                          env=env, timeout=timeout)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"run {spec} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    return {**spec, "loadavg_1min_at_start": load, **json.loads(lines[-1]), "warnings": _warnings(proc.stderr)}


def _warnings(stderr: str, limit: int = 20) -> list[str]:
    """The distinct warning lines a run printed (kept in its record, so oddities are not lost with stderr)."""
    found = dict.fromkeys(line.strip() for line in stderr.splitlines() if "Warning" in line)
    return list(found)[:limit]


def _spread(values) -> dict:
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return {"median": math.nan, "min": math.nan, "max": math.nan}
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def summarise(runs: list[dict]) -> list[dict]:
    """One row per (variant, threads): frames/s, frames per CPU-second, and ratios paired within each repeat."""
    def find(variant, threads, repeat):
        return next((r for r in runs if (r["variant"], r["threads"], r["repeat"]) == (variant, threads, repeat)), None)

    rows = []
    for variant, threads in dict.fromkeys((r["variant"], r["threads"]) for r in runs):
        mine = [r for r in runs if (r["variant"], r["threads"]) == (variant, threads)]
        sb3 = [find(SB3_OPPONENT.get(variant, "sb3"), threads, r["repeat"]) for r in mine]
        base = [find("base", threads, r["repeat"]) for r in mine]
        rows.append({
            "variant": variant, "system": VARIANTS[variant].system, "threads": threads, "repeats": len(mine),
            "description": VARIANTS[variant].description, "fps": _spread([r["fps"] for r in mine]),
            "fps_per_cpu_s": _spread([r["fps_per_cpu_s"] for r in mine]),
            "ratio_vs_sb3": _spread([r["fps"] / s["fps"] for r, s in zip(mine, sb3) if s]),
            "ratio_vs_flowrl_base": _spread([r["fps"] / b["fps"] for r, b in zip(mine, base) if b]),
            "loadavg_1min": _spread([r["loadavg_1min_at_start"] for r in mine]),
            **({"sb3_opponent": SB3_OPPONENT.get(variant, "sb3")} if VARIANTS[variant].system == "flowrl" else {})})
    return rows


def _fmt(s: dict, digits: int = 0, suffix: str = "") -> str:
    if not math.isfinite(s["median"]):
        return "-"
    return f"{s['median']:.{digits}f}{suffix} [{s['min']:.{digits}f}-{s['max']:.{digits}f}]"


def format_table(rows: list[dict]) -> str:
    header = ["variant", "threads", "repeats", "frames/s", "frames/cpu-s", "vs sb3 (paired)", "vs flowrl base",
              "load 1min"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r["variant"], str(r["threads"]), str(r["repeats"]), _fmt(r["fps"], 1), _fmt(r["fps_per_cpu_s"], 1),
                 _fmt(r["ratio_vs_sb3"], 2, "x") if r["system"] == "flowrl" else "-",
                 _fmt(r["ratio_vs_flowrl_base"], 2, "x") if r["system"] == "flowrl" else "-",
                 _fmt(r["loadavg_1min"], 1)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_profile(name: str, profile: dict) -> str:
    total = profile["total_s"]
    lines = [f"cProfile, {name}: {total:.1f} s in total (cProfile inflates Python-heavy parts)"]
    for bucket, seconds in sorted(profile["buckets_s"].items(), key=lambda item: -item[1]):
        lines.append(f"  {seconds / total:6.1%}  {seconds:7.2f} s  {bucket}")
    lines.append("  top own time:")
    for entry in profile["top_own_time"][:10]:
        lines.append(f"    {entry['own_share']:6.1%}  {entry['own_s']:7.2f} s  {entry['calls']:7d}  {entry['function']}")
    return "\n".join(lines)


def _metadata(args: argparse.Namespace) -> dict:
    import mujoco
    import stable_baselines3
    import torch
    import torchrl

    from flowrl.modules.trunk import resolve_precision

    defaults = compose_train_config()
    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "command": " ".join(sys.argv),
            "git_sha": git_sha(), "frames_per_run": args.frames, "frames_per_batch": frames_per_batch(defaults.ppo),
            "repeats": args.repeats, "threads": args.threads, "variant_threads": args.variant_threads,
            "cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "torch": torch.__version__, "torchrl": torchrl.__version__, "mujoco": mujoco.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "tensordict": importlib.metadata.version("tensordict"), "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
            "flowrl_overrides": FLOWRL_OVERRIDES, "sb3_ppo_kwargs": sb3_ppo_kwargs(defaults.ppo),
            "sb3_matched_policy_kwargs": SB3_MATCHED_NETS,
            "variant_overrides": {k: list(v.overrides) for k, v in VARIANTS.items() if v.overrides},
            "model_precision_default": defaults.model.precision,
            "model_precision_auto_resolves_to": resolve_precision("auto", defaults.device),
            "gl_threads_default": defaults.gl_threads,
            "fps": "timed frames / wall seconds from the end of the first PPO iteration to the end of the last",
            "fps_per_cpu_s": "timed frames / CPU seconds over the same span (all threads of the run's process and "
                             "of its env worker processes)",
            "ratio": "flowrl frames/s / sb3 frames/s of the same repeat and thread count (opponents other than "
                     f"sb3: {SB3_OPPONENT})",
            "variants": {k: v.description for k, v in VARIANTS.items()}, "target_ratio_vs_sb3": TARGET_RATIO}


def parse_args(argv=None) -> argparse.Namespace:
    batch = frames_per_batch(compose_train_config().ppo)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=positive_int, default=5 * batch,
                        help=f"frames per training run (a multiple of {batch}; the first batch is untimed)")
    parser.add_argument("--repeats", type=positive_int, default=3, help="interleaved repeats of every run")
    parser.add_argument("--threads", type=positive_int, nargs="+", default=[1, 2],
                        help="torch threads for the flowrl-vs-sb3 rows")
    parser.add_argument("--variants", nargs="*", default=["code_path", "sb3_gl_default", "float32", "critic_gae",
                                                          "gl_default", "low_poly", "sb3_default", "sb3_cnn"],
                        help="extra runs per repeat, at --variant-threads (base and sb3 always run); any of "
                             f"{sorted(VARIANTS)}")
    parser.add_argument("--variant-threads", type=positive_int, default=1, help="torch threads of the variant runs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", action="store_true", help="also profile one flowrl and one sb3 run (cProfile)")
    parser.add_argument("--profile-variants", nargs="*", default=["base", "sb3"],
                        help="which variants --profile profiles")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds allowed per run")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="where to write the JSON results")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return args
    if args.frames % batch or args.frames < 2 * batch:
        parser.error(f"--frames must be a multiple of {batch} and at least {2 * batch} "
                     f"(one untimed batch, then timed ones); got {args.frames}")
    unknown = [v for v in args.variants + args.profile_variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variant(s) {unknown}; expected some of {sorted(VARIANTS)}")
    if not os.environ.get("MUJOCO_GL"):
        parser.error("MUJOCO_GL is not set; run headless as `MUJOCO_GL=egl python bench/train.py` (or osmesa)")
    return args


def main(argv=None) -> dict:
    args = parse_args(argv)
    if args.child:
        print(json.dumps(child_main(json.loads(args.child))))
        return {}
    one_repeat = [(v, t) for t in args.threads for v in ("base", "sb3")]
    one_repeat = list(dict.fromkeys(one_repeat + [(v, args.variant_threads) for v in args.variants]))  # no doubles
    # interleaved: each repeat runs everything once, neighbours in time
    plan = [(repeat, v, t) for repeat in range(args.repeats) for v, t in one_repeat]
    runs = []
    payload = {"metadata": _metadata(args), "rows": [], "runs": runs}
    for k, (repeat, variant, threads) in enumerate(plan):
        spec = {"variant": variant, "threads": threads, "repeat": repeat, "frames": args.frames, "seed": args.seed}
        print(f"[{k + 1}/{len(plan)}] repeat {repeat} {variant} threads={threads} ...", end=" ", file=sys.stderr,
              flush=True)
        runs.append(spawn(spec, args.timeout))
        print(f"{runs[-1]['fps']:.1f} frames/s", file=sys.stderr, flush=True)
        payload["rows"] = summarise(runs)
        write_json(args.out, payload)  # partial results survive an interrupted run
    print(format_table(payload["rows"]))
    warned = dict.fromkeys(w for r in runs for w in r["warnings"])
    if warned:
        print(f"warnings printed by the runs ({len(warned)} distinct):", *warned, sep="\n  ", file=sys.stderr)
    if args.profile:
        payload["profiles"] = {}
        for variant in args.profile_variants:
            spec = {"variant": variant, "threads": args.variant_threads, "repeat": -1, "frames": args.frames,
                    "seed": args.seed, "profile": True}
            result = spawn(spec, args.timeout)
            payload["profiles"][variant] = result
            print("\n" + format_profile(f"{variant}, threads={args.variant_threads}, {args.frames} frames, "
                                        f"{result['wall_s']:.0f} s wall", result["profile"]))
        write_json(args.out, payload)
    print(f"\nwrote {args.out}")
    return payload


if __name__ == "__main__":
    main()
