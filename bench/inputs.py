"""Env-steps/s of Chaser2d with each agent input, as ratios to the plain image input measured in the same run.

Every mode is ``TransformedEnv(make_env("chaser2d", num_envs=8), <input transforms>)`` driven the way a collector
drives it (``step_and_maybe_reset`` with random actions, so resets at truncation are included). One env-step is one
instance advanced one step, everything the input needs included (rendering, ground-truth flow, the flow net):

* ``image``: no transform, the env's uint8 pixels (the reference, ratio 1);
* ``stack``: FrameStackTransform ``[cur, prev] / 255``; ``diff``: FrameDiffTransform ``[cur, prev - cur] / 255``;
* ``gt_flow``: ``make_env(..., gt_flow=True)`` + GroundTruthFlowTransform ``[flow_gt, image / 255]``; the env's exact
  flow comes from the raster renderer's ray tests (``flowrl/render/raster_flow.py``), computed in float64 and
  emitted as float32 like the MuJoCo-based path (its precision is the flow's definition, not a speed knob);
* ``gt_flow_env``: the env's ``flow_gt`` alone, no transform (what the exact flow itself costs the env);
* ``gt_flow_mujoco``: ``gt_flow`` with ``renderer="mujoco"``: MuJoCo draws the frames and the flow comes from its
  segmentation and depth renders (the path of the 3D and locomotion tasks);
* ``flow``: FlowTransform(TinyFlowNet(6), with_image=True) in its default precision, ``auto``: bf16 autocast with
  channels_last on a CPU with native bf16 units (AVX512-BF16/AMX), float32 elsewhere (the table says which ran, why);
* ``flow_fp32``: the same in float32, to show what the default precision buys (the same as ``flow`` without bf16
  units).

The net has random weights (the cost does not depend on them). Modes are interleaved repeat by repeat and each
ratio is taken within one repeat, so a shared, noisy machine affects numerator and denominator alike; results are
median [min-max] over repeats. Two rates: env-steps per wall-clock second, and per CPU-second of this process (all
its threads, Mesa's render threads included), which other jobs on a shared machine disturb much less.
Timings are reported, never asserted.

Run: ``MUJOCO_GL=egl python bench/inputs.py [--steps 60] [--repeats 3] [--threads N] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
import torchrl
from torchrl.envs import TransformedEnv

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when this file is not run as a script
from _common import write_json  # noqa: E402

from flowrl import keys
from flowrl.envs import make_env
from flowrl.modules import TinyFlowNet
from flowrl.transforms import FlowTransform, FrameDiffTransform, FrameStackTransform, GroundTruthFlowTransform

NUM_ENVS = 8
WARMUP_STEPS = 10
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "inputs.json"


def _flow_net() -> TinyFlowNet:
    return TinyFlowNet(6, generator=torch.Generator().manual_seed(0))


MODES = {
    # name: (extra make_env kwargs, transform factory or None)
    "image": ({}, None),
    "stack": ({}, FrameStackTransform),
    "diff": ({}, FrameDiffTransform),
    "gt_flow": ({"gt_flow": True}, GroundTruthFlowTransform),
    "gt_flow_env": ({"gt_flow": True}, None),
    "gt_flow_mujoco": ({"gt_flow": True, "renderer": "mujoco"}, GroundTruthFlowTransform),
    "flow": ({}, lambda: FlowTransform(_flow_net(), with_image=True)),
    "flow_fp32": ({}, lambda: FlowTransform(_flow_net(), with_image=True, precision="float32", channels_last=False)),
}
OUTPUT_KEY = {"image": keys.PIXELS, "stack": keys.PIXELS_STACK, "diff": keys.PIXELS_DIFF, "gt_flow": keys.FLOW_IMAGE,
              "gt_flow_env": keys.FLOW_GT, "gt_flow_mujoco": keys.FLOW_IMAGE, "flow": keys.FLOW_IMAGE,
              "flow_fp32": keys.FLOW_IMAGE}


class Meter:
    """One mode's env, kept between repeats so that only steady-state stepping is timed."""

    def __init__(self, name: str, seed: int):
        kwargs, factory = MODES[name]
        env = make_env("chaser2d", num_envs=NUM_ENVS, seed=seed, **kwargs)
        self.name, self.env = name, TransformedEnv(env, factory()) if factory is not None else env
        self.td = self.env.reset()
        self.run(WARMUP_STEPS)
        shape = tuple(self.td[OUTPUT_KEY[name]].shape)
        self.input_shape, self.input_dtype = shape, str(self.td[OUTPUT_KEY[name]].dtype)
        flow = getattr(self.env, "transform", None)  # the mode's one transform
        self.precision = None if not isinstance(flow, FlowTransform) else {"precision": flow.precision, "why": flow.precision_reason,
                                                    "channels_last": flow.channels_last}

    def run(self, steps: int) -> tuple[float, float]:
        """Steps ``steps`` times; returns the elapsed wall-clock and CPU seconds (this process, all threads)."""
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            self.td.set(keys.ACTION, self.env.action_spec.rand())
            _, self.td = self.env.step_and_maybe_reset(self.td)
        return time.perf_counter() - wall, time.process_time() - cpu


def _summary(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=60, help="timed steps of all 8 envs per mode and repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's own choice)")
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    if "image" not in args.modes:
        parser.error("--modes must include image, the reference of every ratio")
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)  # the random actions

    meters = {name: Meter(name, args.seed) for name in args.modes}
    clocks = ("wall", "cpu")
    rates = {clock: {name: [] for name in args.modes} for clock in clocks}
    ratios = {clock: {name: [] for name in args.modes} for clock in clocks}
    for _ in range(args.repeats):
        for name, meter in meters.items():
            for clock, seconds in zip(clocks, meter.run(args.steps)):
                rates[clock][name].append(args.steps * NUM_ENVS / seconds)
        for clock in clocks:
            for name in args.modes:
                ratios[clock][name].append(rates[clock][name][-1] / rates[clock]["image"][-1])
    for meter in meters.values():
        meter.env.close()

    results = {
        name: {"input_key": OUTPUT_KEY[name], "input_shape": meters[name].input_shape,
               "input_dtype": meters[name].input_dtype, "flow_net_precision": meters[name].precision,
               "env_steps_per_s": rates["wall"][name], "env_steps_per_s_summary": _summary(rates["wall"][name]),
               "ratio_to_image": _summary(ratios["wall"][name]),
               "env_steps_per_cpu_s": rates["cpu"][name], "env_steps_per_cpu_s_summary": _summary(rates["cpu"][name]),
               "cpu_ratio_to_image": _summary(ratios["cpu"][name])}
        for name in args.modes
    }
    record = {
        "command": "MUJOCO_GL=egl python bench/inputs.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": platform.platform(),
        "processor": platform.processor(), "torch": torch.__version__, "torchrl": torchrl.__version__,
        "torch_threads": torch.get_num_threads(), "load_average_1_5_15min": list(os.getloadavg()),
        "task": "chaser2d", "num_envs": NUM_ENVS, "steps": args.steps,
        "repeats": args.repeats, "modes": results,
    }
    print(f"chaser2d, {NUM_ENVS} envs, {args.steps} steps x {args.repeats} repeats, torch threads "
          f"{torch.get_num_threads()}, load average {os.getloadavg()[0]:.1f}; median [min-max] over repeats")
    for name, meter in meters.items():
        if meter.precision is not None:
            print(f"{name}: TinyFlowNet in {meter.precision['precision']} (channels_last={meter.precision['channels_last']})"
                  f" because {meter.precision['why']}")
    print(f"{'mode':<14} {'input':<26} {'env-steps/s':>16} {'ratio':>18} {'env-steps/cpu-s':>18} {'cpu ratio':>18}")
    for name, r in results.items():
        shape = f"{r['input_key']} {list(r['input_shape'][1:])}"
        cells = []
        for rate, ratio in (("env_steps_per_s_summary", "ratio_to_image"),
                            ("env_steps_per_cpu_s_summary", "cpu_ratio_to_image")):
            s, q = r[rate], r[ratio]
            cells.append(f"{s['median']:>5.0f} [{s['min']:.0f}-{s['max']:.0f}]".rjust(17)
                         + f"{q['median']:>6.2f} [{q['min']:.2f}-{q['max']:.2f}]".rjust(19))
        print(f"{name:<14} {shape:<26}" + "".join(cells))
    write_json(args.out, record)
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
