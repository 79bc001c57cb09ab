"""TinyFlowNet on CUDA: ``FlowTransform`` on the GPU against the CPU on the same pairs, and pairs/s beside the paper.

The pairs are real Chaser2d frames (random actions, ``make_env("chaser2d", num_envs=8, seed=0)``) run through the
shipped Chaser2d net. Accuracy: ‖f_cuda − f_cpu‖ / ‖f_cpu‖ and the largest difference in pixels, both in float32.
Speed: pairs/s of the bare net at batch 8 (the RL loop's) and 64, float32, CUDA-synchronised, median of
``--repeats``, beside the 1,800 pairs/s the paper reports for TinyFlowNet on a GTX 1080 Ti. Timings are reported,
never asserted. Part of ``bench/gpu_smoke.sh``.

Run: ``MUJOCO_GL=egl python bench/gpu_flow.py [--repeats 5] [--out bench/results/gpu_flow.json]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when this file is not run as a script
from _common import write_json  # noqa: E402

from flowrl import keys  # noqa: E402
from flowrl.envs import make_env  # noqa: E402
from flowrl.transforms import FlowTransform  # noqa: E402
from flowrl.transforms import functional as F  # noqa: E402

PAPER_PAIRS_PER_S = 1800
"""TinyFlowNet's speed in the paper (GTX 1080 Ti)."""


def chaser2d_pairs(steps: int = 8) -> torch.Tensor:
    """``[8 * steps, 6, 84, 84]`` float pairs ([prev, cur] / 255) from 8 Chaser2d envs under random actions."""
    env = make_env("chaser2d", num_envs=8, seed=0)
    torch.manual_seed(0)
    td, pairs = env.reset(), []
    for _ in range(steps):
        prev = td[keys.PIXELS]
        td = env.step(td.set(keys.ACTION, env.action_spec.rand()))["next"]
        pairs.append(F.flow_net_pair(prev, td[keys.PIXELS]))
    env.close()
    return torch.cat(pairs)


def pairs_per_s(net: torch.nn.Module, batch: int, repeats: int, seconds: float = 1.0) -> list[float]:
    x = torch.rand(batch, 6, 84, 84, device="cuda", generator=torch.Generator("cuda").manual_seed(0))
    rates = []
    with torch.inference_mode():
        for _ in range(3):
            net(x)  # warm-up: cuDNN picks its kernels
        for _ in range(repeats):
            torch.cuda.synchronize()
            start, n = time.perf_counter(), 0
            while time.perf_counter() - start < seconds:
                net(x)
                n += 1
            torch.cuda.synchronize()
            rates.append(n * batch / (time.perf_counter() - start))
    return rates


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "gpu_flow.json")
    args = parser.parse_args(argv)
    if not torch.cuda.is_available():
        raise SystemExit("bench/gpu_flow.py needs a CUDA device (torch.cuda.is_available() is False)")
    pairs = chaser2d_pairs()
    cpu = FlowTransform(task="chaser2d", precision="float32", device="cpu")
    gpu = FlowTransform(task="chaser2d", precision="auto", device="cuda")
    f_cpu, f_gpu = cpu.predict(pairs), gpu.predict(pairs)
    rel = float((f_gpu - f_cpu).norm() / f_cpu.norm())
    max_px = float((f_gpu - f_cpu).abs().max())
    print(f"{torch.cuda.get_device_name()}: FlowTransform on cuda ({gpu.precision}: {gpu.precision_reason}) vs cpu "
          f"float32 on {len(pairs)} Chaser2d pairs: relative difference {rel:.2e}, largest {max_px:.2e} px; "
          f"flow on {f_gpu.device} (the images' device)")
    speed = {}
    print(f"{'batch':>5} {'pairs/s (median [min-max])':>30} {'vs paper 1,800':>15}")
    for batch in (8, 64):
        rates = pairs_per_s(gpu.flownet, batch, args.repeats)
        med = statistics.median(rates)
        speed[batch] = {"median": med, "min": min(rates), "max": max(rates), "ratio_to_paper": med / PAPER_PAIRS_PER_S}
        print(f"{batch:>5} {med:>12.0f} [{min(rates):.0f}-{max(rates):.0f}]{'':>8} {med / PAPER_PAIRS_PER_S:>14.2f}x")
    result = {"command": " ".join(["python", "bench/gpu_flow.py", *(sys.argv[1:] if argv is None else argv)]),
              "date": time.strftime("%Y-%m-%d %H:%M:%S"), "device": torch.cuda.get_device_name(),
              "torch": torch.__version__, "cuda": torch.version.cuda, "pairs": len(pairs),
              "precision_cuda": gpu.precision, "cuda_vs_cpu_relative_difference": rel,
              "cuda_vs_cpu_max_abs_px": max_px, "pairs_per_s": speed, "paper_pairs_per_s": PAPER_PAIRS_PER_S}
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
