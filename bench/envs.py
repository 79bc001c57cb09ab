"""Env-steps/s of every flowrl task at 84x84 pixels, against dm_control's plain ``physics.render`` path.

One env-step is one instance advanced one step, rendering included. The reference, flowrl in-process
(n = 1, 8) and flowrl in ``ParallelEnv(2)`` are measured interleaved, repeat by repeat, so that each ratio
compares neighbours in time on a shared, noisy machine. Tasks that the raster renderer can draw (the 2D
tasks) are measured with both renderers, ``renderer="mujoco"`` and ``"raster"``. What each column means:
bench/README.md. Timings are reported, never asserted. Rows of tasks not measured in this run are kept from
the previous results file (each row records the run it came from).

Run: ``MUJOCO_GL=egl python bench/envs.py [--steps 400] [--repeats 3] [--tasks chaser2d ...] [--profile]``.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import functools
import importlib.metadata
import json
import math
import multiprocessing
import os
import platform
import pstats
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when this file is not run as a script
from _common import cpu_seconds_of, git_sha, positive_int, write_json  # noqa: E402
import torchrl
from torchrl.envs import ParallelEnv
from tqdm import tqdm

from flowrl.envs import TASKS, make_env

RENDER_SIZE = 84
WARMUP_ENV_STEPS = 64
"""Env-steps run untimed after start-up (GL contexts, first frames, worker spawn) before any timing."""
NUM_ENVS = (1, 8)
PARALLEL_WORKERS = 2
PAPER_QUALITY_TASKS = ("chaser2d",)
TARGET_RATIO = 10.0
TARGET_PER_CORE_2D = 400.0
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "envs.json"


# ------------------------------------------------------------------ what is measured
class FlowrlMeter:
    """A flowrl env (in-process or ParallelEnv) driven with random actions, as a collector drives it."""

    def __init__(self, label: str, env, instances: int, cores: int, quality: str, worker_pids=(),
                 renderer: str = "mujoco"):
        self.label, self.env, self.instances, self.cores, self.quality = label, env, instances, cores, quality
        self.renderer = renderer
        self.worker_pids = tuple(worker_pids)
        self._td = None

    def start(self) -> None:
        self._td = self.env.reset()
        self.advance(max(1, WARMUP_ENV_STEPS // self.instances))

    def advance(self, batched_steps: int) -> None:
        td, spec = self._td, self.env.action_spec
        for _ in range(batched_steps):
            td.set("action", spec.rand())
            _, td = self.env.step_and_maybe_reset(td)
        self._td = td

    def cpu_seconds(self) -> float:
        """This process's CPU seconds plus its workers'; NaN if a worker is gone (its share is then unknown)."""
        readings = [cpu_seconds_of(pid) for pid in self.worker_pids]
        return time.process_time() + sum(math.nan if r is None else r for r in readings)

    def close(self) -> None:
        self.env.close()


class ReferenceMeter:
    """dm_control's plain path for the same scene: one Physics, default render flags, every task camera.

    The scene is the task's compiled model, passed to dm_control as an MJB binary: for the 2D tasks that is
    ``Physics.from_xml_path(<task xml>)``; the 3D tasks compile theirs through ``MjSpec`` with include files
    from gymnasium-robotics, which a bare XML path cannot reproduce. The physics starts from the env's
    reset state, and ``scene_difference`` records the mean |pixel difference| between the reference's frame
    and flowrl's ``render_quality="paper"`` frame of that state (MuJoCo's default flags, so 0 means the same
    scene; the multi-texture task differs by its re-painted background only).
    """

    label, cores, quality, renderer = "dm_control physics.render", 1, "dm_control default", "dm_control"

    def __init__(self, task: str, seed: int):
        from dm_control import mujoco as dm_mujoco  # its GL backend is chosen at import, from MUJOCO_GL

        env = make_env(task, num_envs=1, seed=seed, render_quality="paper", renderer="mujoco")
        try:
            # Serialised before the first render: flowrl's renderer edits model.vis when it makes its context.
            binary = np.empty(mujoco.mj_sizeModel(env.model), dtype=np.uint8)
            mujoco.mj_saveModel(env.model, None, binary)
            self.physics = dm_mujoco.Physics.from_byte_string(binary.tobytes())
            flowrl_frames = env.reset()["pixels"][0].numpy().astype(np.int64)  # [3 * cameras, H, W]
            what = mujoco.mjtState.mjSTATE_INTEGRATION
            state = np.empty(mujoco.mj_stateSize(env.model, what))
            mujoco.mj_getState(env.model, env.physics[0], state, what)
        finally:
            env.close()
        mujoco.mj_setState(self.physics.model.ptr, self.physics.data.ptr, state, what)
        self.physics.forward()
        self.frame_skip, self.cameras, self.instances = TASKS[task].FRAME_SKIP, TASKS[task].CAMERAS, 1
        frames = [self.physics.render(RENDER_SIZE, RENDER_SIZE, camera_id=c) for c in self.cameras]
        reference = np.concatenate([f.transpose(2, 0, 1) for f in frames]).astype(np.int64)
        self.scene_difference = float(np.abs(reference - flowrl_frames).mean())
        self.rng = np.random.default_rng(seed)
        low, high = self.physics.model.actuator_ctrlrange.T
        self._ctrl_range = (low.copy(), high.copy())

    def start(self) -> None:
        self.advance(WARMUP_ENV_STEPS)

    def advance(self, steps: int) -> None:
        physics = self.physics
        for _ in range(steps):
            physics.data.ctrl[:] = self.rng.uniform(*self._ctrl_range)
            for _ in range(self.frame_skip):
                physics.step()
            for camera in self.cameras:
                physics.render(RENDER_SIZE, RENDER_SIZE, camera_id=camera)

    def cpu_seconds(self) -> float:
        return time.process_time()  # includes dm_control's render thread

    def close(self) -> None:
        self.physics.free()


def _in_process(task: str, n: int, seed: int, quality: str = "fast", renderer: str = "mujoco") -> FlowrlMeter:
    env = make_env(task, num_envs=n, seed=seed, render_quality=quality, renderer=renderer)
    return FlowrlMeter("in-process", env, instances=n, cores=1, quality=quality, renderer=renderer)


def _parallel(task: str, n: int, seed: int, renderer: str = "mujoco") -> FlowrlMeter:
    per_worker = max(n // PARALLEL_WORKERS, 1)
    before = {p.pid for p in multiprocessing.active_children()}
    env = ParallelEnv(PARALLEL_WORKERS, functools.partial(make_env, task, num_envs=per_worker, renderer=renderer),
                      create_env_kwargs=[{"seed": seed + w * per_worker} for w in range(PARALLEL_WORKERS)],
                      mp_start_method="spawn", metadata_from_workers=True)  # no env (nor renderer) in the parent
    env.reset()  # starts the workers, so that their pids can be told apart from other envs'
    pids = {p.pid for p in multiprocessing.active_children()} - before
    return FlowrlMeter(f"ParallelEnv({PARALLEL_WORKERS})", env, instances=per_worker * PARALLEL_WORKERS,
                       cores=PARALLEL_WORKERS, quality="fast", worker_pids=pids, renderer=renderer)


def _renderers(task: str) -> tuple[str, ...]:
    """The renderers measured for ``task``: MuJoCo's always, flowrl's raster renderer where it can draw it."""
    return ("mujoco", "raster") if TASKS[task].RASTER else ("mujoco",)


def _setup_count(task: str) -> int:
    return 1 + 2 * len(NUM_ENVS) * len(_renderers(task)) + (task in PAPER_QUALITY_TASKS)


def _build_meters(task: str, seed: int, meters: list) -> None:
    """Appends every setup of ``task`` to ``meters``, reference first (so a failure leaves closable ones)."""
    meters.append(ReferenceMeter(task, seed))
    for renderer in _renderers(task):
        meters.extend(_in_process(task, n, seed, renderer=renderer) for n in NUM_ENVS)
    if task in PAPER_QUALITY_TASKS:
        meters.append(_in_process(task, max(NUM_ENVS), seed, quality="paper"))
    for renderer in _renderers(task):
        meters.extend(_parallel(task, n, seed, renderer=renderer) for n in NUM_ENVS)


def _time_chunk(meter, env_steps: int) -> dict:
    batched_steps = max(1, math.ceil(env_steps / meter.instances))
    cpu0, t0 = meter.cpu_seconds(), time.perf_counter()
    meter.advance(batched_steps)
    wall, cpu = time.perf_counter() - t0, meter.cpu_seconds() - cpu0
    return {"env_steps": batched_steps * meter.instances, "wall_s": wall, "cpu_s": cpu}


# ------------------------------------------------------------------ statistics and report
def _spread(values: list[float]) -> dict:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return {"median": math.nan, "min": math.nan, "max": math.nan}
    return {"median": statistics.median(finite), "min": min(finite), "max": max(finite)}


def _per_cpu_second(chunks: list[dict]) -> list[float]:
    return [c["env_steps"] / c["cpu_s"] if c["cpu_s"] > 0 else math.nan for c in chunks]


def _summarise(task: str, meter, chunks: list[dict], reference_chunks: list[dict], scene_diff: float) -> dict:
    rate = [c["env_steps"] / c["wall_s"] for c in chunks]
    per_core = [r / meter.cores for r in rate]
    ref_per_core = [c["env_steps"] / c["wall_s"] for c in reference_chunks]
    ratio = [p / q for p, q in zip(per_core, ref_per_core)]  # paired: measured in the same repeat
    per_cpu_s, ref_per_cpu_s = _per_cpu_second(chunks), _per_cpu_second(reference_chunks)
    is_reference = isinstance(meter, ReferenceMeter)
    row = {"task": task, "setup": meter.label, "instances": meter.instances, "cores": meter.cores,
           "render_quality": meter.quality, "renderer": meter.renderer, "cameras": len(TASKS[task].CAMERAS),
           "env_steps_per_s": _spread(rate), "per_core": _spread(per_core),
           "per_cpu_second": _spread(per_cpu_s), "ratio_vs_reference": _spread(ratio),
           "cpu_ratio_vs_reference": _spread([p / q for p, q in zip(per_cpu_s, ref_per_cpu_s)]), "repeats": chunks}
    if is_reference:
        row["mean_abs_diff_vs_flowrl_paper_frame"] = scene_diff
    is_2d = TASKS[task].RASTER   # the 2D tasks are the ones the raster renderer can draw
    row["meets_10x"] = None if is_reference else row["ratio_vs_reference"]["median"] >= TARGET_RATIO
    row["meets_400_per_core"] = (None if is_reference or not is_2d
                                 else row["per_core"]["median"] >= TARGET_PER_CORE_2D)
    return row


def _fmt(spread: dict, digits: int = 0) -> str:
    return f"{spread['median']:.{digits}f} [{spread['min']:.{digits}f}-{spread['max']:.{digits}f}]"


def _flag(value) -> str:
    return "-" if value is None else ("yes" if value else "NO")


def format_table(rows: list[dict]) -> str:
    """A Markdown table of the rows: medians over repeats with [min-max]."""
    header = ["task", "setup", "renderer", "quality", "instances", "cores", "env-steps/s", "per core", "steps/cpu-s",
              "ratio vs ref", "cpu ratio", ">=10x", ">=400/core"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r["task"], r["setup"], r.get("renderer", "mujoco"), r["render_quality"], str(r["instances"]),
                 str(r["cores"]),
                 _fmt(r["env_steps_per_s"]), _fmt(r["per_core"]), _fmt(r["per_cpu_second"]),
                 _fmt(r["ratio_vs_reference"], 2) + "x", _fmt(r["cpu_ratio_vs_reference"], 2) + "x",
                 _flag(r["meets_10x"]), _flag(r["meets_400_per_core"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _load_average() -> list[float] | None:
    """1/5/15-minute load averages: how busy the shared machine was (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _metadata(args: argparse.Namespace, load_at_start) -> dict:
    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "command": " ".join(sys.argv),
            "git_sha": git_sha(), "steps": args.steps, "repeats": args.repeats, "warmup_env_steps": WARMUP_ENV_STEPS,
            "load_average_start": load_at_start, "load_average_end": _load_average(),
            "cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "torch": torch.__version__, "torchrl": torchrl.__version__, "mujoco": mujoco.__version__,
            "dm_control": importlib.metadata.version("dm_control"), "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
            "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"), "torch_threads_in_process": 1,
            "per_core": "in-process and reference rows: env-steps/s / 1; ParallelEnv(2): env-steps/s / 2 workers",
            "ratio": "per core / dm_control per core, paired per repeat",
            "cpu_ratio": "steps/cpu-s / dm_control steps/cpu-s, paired per repeat (less disturbed by other load)",
            "targets": {"ratio": TARGET_RATIO, "per_core_2d": TARGET_PER_CORE_2D}}


def profile_in_process(task: str, n: int, env_steps: int, top: int = 12) -> list[dict]:
    """cProfile of ``make_env(task, num_envs=n)`` (its default renderer) stepped like the in-process rows; the top
    costs by own time."""
    meter = _in_process(task, n, seed=0, renderer="auto")
    try:
        meter.start()
        profiler = cProfile.Profile()
        profiler.runcall(meter.advance, max(1, env_steps // n))
    finally:
        meter.close()
    stats = pstats.Stats(profiler).stats  # {(file, line, name): (prim calls, calls, own s, cumulative s, callers)}
    total = sum(own for _, _, own, _, _ in stats.values())
    ranked = sorted(stats.items(), key=lambda item: item[1][2], reverse=True)[:top]
    return [{"function": name if file == "~" else f"{Path(file).name}:{line}({name})",  # "~": a built-in
             "calls": calls, "own_s": own, "cumulative_s": cum, "own_share": own / total}
            for (file, line, name), (_, calls, own, cum, _) in ranked]


def _with_rows_kept(path: Path, rows: list[dict], tasks: list[str]) -> list[dict]:
    """``rows``, then the rows of every other task from the results file at ``path`` (if any), in task order.

    A run of a few tasks thereby updates their rows without dropping the others'; a kept row without a
    ``run`` field gets its file's date, and one without a ``renderer`` MuJoCo's (all rows before the raster
    renderer were MuJoCo's).
    """
    try:
        previous = json.loads(path.read_text())
    except (OSError, ValueError):
        return rows
    kept = [r for r in previous.get("rows", []) if r.get("task") not in tasks]
    for r in kept:
        r.setdefault("run", previous.get("metadata", {}).get("date"))
        r.setdefault("renderer", "dm_control" if r.get("setup") == ReferenceMeter.label else "mujoco")
    order = {task: k for k, task in enumerate(TASKS)}
    return sorted(rows + kept, key=lambda r: order.get(r["task"], len(order)))  # stable: setups keep their order


# ------------------------------------------------------------------ entry point
def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=400, help="env-steps per repeat and setup")
    parser.add_argument("--repeats", type=positive_int, default=3, help="timed repeats per setup")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), help=f"tasks to measure (default: {list(TASKS)})")
    parser.add_argument("--profile", action="store_true",
                        help="also cProfile the first task in-process at n=8 and print its top costs")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="where to write the JSON results")
    args = parser.parse_args(argv)
    unknown = [t for t in args.tasks if t not in TASKS]
    if unknown:
        parser.error(f"unknown task(s) {unknown}; expected some of {sorted(TASKS)}")
    if not os.environ.get("MUJOCO_GL"):
        parser.error("MUJOCO_GL is not set; run headless as `MUJOCO_GL=egl python bench/envs.py` (or osmesa)")
    return args


def main(argv=None) -> list[dict]:
    args = parse_args(argv)
    torch.manual_seed(0)  # action_spec.rand() draws from torch's global generator
    load_at_start = _load_average()
    rows = []
    n_setups = sum(_setup_count(t) for t in args.tasks)
    with tqdm(total=n_setups * args.repeats, desc="measuring", file=sys.stderr) as bar:
        for task in args.tasks:
            # An in-process env then uses one core for torch, as ParallelEnv's workers do. Set per task because
            # ParallelEnv.close() raises the parent's thread count again (torchrl 0.15 batched_envs.py:1510).
            torch.set_num_threads(1)
            bar.set_postfix_str(f"{task}: starting")
            meters = []
            try:
                _build_meters(task, seed=0, meters=meters)  # start-up (worker spawn, GL contexts) is not timed
                for meter in meters:
                    meter.start()
                chunks = {id(m): [] for m in meters}
                for _ in range(args.repeats):  # interleaved, so each repeat compares neighbours in time
                    for meter in meters:
                        bar.set_postfix_str(f"{task}: {meter.label} n={meter.instances} {meter.renderer} "
                                            f"{meter.quality}")
                        chunks[id(meter)].append(_time_chunk(meter, args.steps))
                        bar.update()
                reference = chunks[id(meters[0])]
                rows += [_summarise(task, m, chunks[id(m)], reference, meters[0].scene_difference) for m in meters]
            finally:
                for meter in meters:
                    meter.close()
    print(format_table(rows))
    diffs = {r["task"]: round(r["mean_abs_diff_vs_flowrl_paper_frame"], 3) for r in rows
             if "mean_abs_diff_vs_flowrl_paper_frame" in r}
    print(f"\nsame scene: mean |reference frame - flowrl render_quality='paper' frame| per task: {diffs}")
    metadata = _metadata(args, load_at_start)
    for row in rows:
        row["run"] = metadata["date"]
    payload = {"metadata": metadata, "rows": _with_rows_kept(args.out, rows, args.tasks)}
    if args.profile:
        payload["profile"] = profile_in_process(args.tasks[0], max(NUM_ENVS), args.steps)
        payload["profile_setup"] = {"task": args.tasks[0], "instances": max(NUM_ENVS),
                                    "renderer": "raster" if TASKS[args.tasks[0]].RASTER else "mujoco"}
        print(f"\ncProfile, {args.tasks[0]} in-process n={max(NUM_ENVS)}, default renderer, {args.steps} env-steps "
              "(own time):")
        for entry in payload["profile"]:
            print(f"  {entry['own_share']:6.1%}  {entry['own_s']:7.3f} s  {entry['calls']:7d}  {entry['function']}")
    write_json(args.out, payload)
    print(f"\nwrote {args.out}")
    return rows


if __name__ == "__main__":
    main()
