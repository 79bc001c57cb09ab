"""TinyFlowNet inference throughput on CPU: pairs/s per variant, batch and thread count, FLOPs and accuracy.

Variants: float32; channels_last; bf16 autocast (plain and channels_last); torch.compile of float32 and of bf16
channels_last, the latter also with inductor freezing (dynamo is reset before each variant so recompile limits of
one cannot leak into the next). ``FlowTransform``'s default, ``precision=auto``, is ``bf16_cl`` on a CPU with native
bf16 units (AVX512-BF16/AMX) and ``fp32`` elsewhere, where bf16 autocast is emulated; the first line printed says
which this CPU gets and why (also in the JSON, ``precision_auto``).
Accuracy of each fast variant: ‖f_fast − f_32‖ / ‖f_32‖ against eager float32 on a fixed batch of random pairs;
with ``--checkpoint`` and ``--dataset``, also each variant's EPE (all and moving pixels) on the dataset's held-out
pairs and its relative change from float32's EPE (issue target: within 1%).
FLOPs per pair are counted from the layer shapes (2 FLOPs per multiply-add).

    MUJOCO_GL=egl python bench/flow.py                      # full table, writes bench/results/flow.json
    python bench/flow.py --checkpoint flowrl/checkpoints/chaser2d.pt --dataset data/flow/chaser2d_gt.h5
    python bench/flow.py --batches 8 --threads 1 --repeats 3   # a quick look
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
from omegaconf import OmegaConf

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _common, also when this file is not run as a script
from _common import write_json  # noqa: E402

from flowrl.config import FLOW_CONFIG_DIR
from flowrl.modules.precision import native_bf16, precision_choice
from flowrl.flow.dataset import load_pairs
from flowrl.flow.losses import flow_metrics
from flowrl.modules import TinyFlowNet, flow_net_input, load_tinyflownet

EXPECTED_GFLOP_2D = 0.93  # counted by hand from TinyFlowNet's layer shapes
MAX_SAFE_REL_ERROR = 0.01
RL_BATCH = 8  # 8 envs act in lockstep

VARIANTS = {
    # name: (channels_last, bf16 autocast, torch.compile, inductor freezing: weights folded as constants)
    "fp32": (False, False, False, False),
    "fp32_cl": (True, False, False, False),
    "bf16": (False, True, False, False),
    "bf16_cl": (True, True, False, False),
    "compile_fp32_cl": (True, False, True, False),
    "compile_bf16_cl": (True, True, True, False),
    "compile_bf16_cl_freeze": (True, True, True, True),
}


def count_flops(net: TinyFlowNet, height: int = 84, width: int = 84) -> int:
    """FLOPs of one pair, 2 per multiply-add, from the shapes every conv layer actually sees (via hooks)."""
    macs = []

    def hook(module, inputs, output):
        k = module.kernel_size[0] * module.kernel_size[1]
        if isinstance(module, torch.nn.ConvTranspose2d):  # every input pixel scatters a k×k×C_out block
            macs.append(inputs[0][0].numel() * module.out_channels * k)
        else:  # every output pixel gathers a k×k×C_in window (zero padding included, as usual)
            macs.append(output[0].numel() * module.in_channels * k)

    handles = [m.register_forward_hook(hook) for m in net.modules() if isinstance(m, torch.nn.modules.conv._ConvNd)]
    with torch.no_grad():
        net(torch.zeros(1, net.in_channels, height, width))
    for h in handles:
        h.remove()
    return 2 * sum(macs)


def fixed_pairs(in_channels: int, batch: int, seed: int) -> torch.Tensor:
    """Random uint8 frames from a seeded generator, as the net sees them ([prev, cur] / 255)."""
    g = torch.Generator().manual_seed(seed)
    prev, cur = (torch.randint(0, 256, (batch, in_channels // 2, 84, 84), dtype=torch.uint8, generator=g) for _ in "pc")
    return flow_net_input(prev, cur)


def make_runner(net: TinyFlowNet, variant: str):
    """Returns ``run(pair) -> flow`` (float32) for one variant; the caller keeps the pair in the right memory format."""
    channels_last, bf16, compiled, freezing = VARIANTS[variant]
    model = net.to(memory_format=torch.channels_last if channels_last else torch.contiguous_format)
    # Freezing treats the weights as constants (prepacked for oneDNN): inference only, recompile after any update.
    forward = torch.compile(model, dynamic=False, options={"freezing": freezing}) if compiled else model

    def run(pair: torch.Tensor) -> torch.Tensor:
        ctx = torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()
        with torch.inference_mode(), ctx:
            return forward(pair)[0].float()

    return run


def prepare(pair: torch.Tensor, variant: str) -> torch.Tensor:
    return pair.contiguous(memory_format=torch.channels_last) if VARIANTS[variant][0] else pair.contiguous()


def time_variant(run, pair: torch.Tensor, repeats: int, seconds: float, warmup: int):
    """Per repeat (each runs for at least ``seconds``): pairs per wall second and pairs per CPU second of this
    process; and the time of the first (compiling) call.

    On a shared machine the wall rate drops with other load; the CPU rate (with 1 thread) stays closer to what
    one uncontended core gives, so both are kept.
    """
    t0 = time.perf_counter()
    run(pair)
    first_call_s = time.perf_counter() - t0
    for _ in range(warmup):
        run(pair)
    wall_rates, cpu_rates = [], []
    for _ in range(repeats):
        calls, t0, c0 = 0, time.perf_counter(), time.process_time()
        while True:
            run(pair)
            calls += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= seconds:
                break
        wall_rates.append(calls * pair.shape[0] / elapsed)
        cpu_rates.append(calls * pair.shape[0] / max(time.process_time() - c0, 1e-9))
    return wall_rates, cpu_rates, first_call_s


def gemm_ceiling(threads: int, size: int = 1024, seconds: float = 1.0, repeats: int = 3) -> dict[str, float]:
    """The best GFLOP/s of a square float32 and bfloat16 matmul with ``threads`` torch threads.

    A convolution net cannot run faster than the matmul units it is lowered to, so ``ceiling / GFLOP per pair`` is
    the pairs/s no kernel choice can beat on this machine (the target's reachability, measured in the same run).
    """
    torch.set_num_threads(threads)
    best = {}
    for name, dtype in (("fp32", torch.float32), ("bf16", torch.bfloat16)):
        a, b = torch.rand(size, size).to(dtype), torch.rand(size, size).to(dtype)
        rates = []
        for _ in range(repeats):
            calls, t0 = 0, time.perf_counter()
            while (elapsed := time.perf_counter() - t0) < seconds or calls < 2:
                a @ b
                calls += 1
            rates.append(2 * size**3 * calls / elapsed / 1e9)
        best[name] = max(rates)
    return best


def relative_errors(net: TinyFlowNet, variants: list[str], batch: int, seed: int) -> dict[str, float]:
    """‖f_variant − f_fp32‖ / ‖f_fp32‖ over one fixed batch (Frobenius norm over the whole batch)."""
    pair = fixed_pairs(net.in_channels, batch, seed)
    reference = make_runner(net, "fp32")(prepare(pair, "fp32"))
    errors = {}
    for variant in variants:
        torch._dynamo.reset()
        out = make_runner(net, variant)(prepare(pair, variant))
        errors[variant] = float((out - reference).norm() / reference.norm())
    return errors


def validation_epe(net: TinyFlowNet, variants: list[str], dataset: Path, batch: int = 50) -> dict[str, dict]:
    """Each variant's EPE on the held-out pairs of ``dataset``, and its relative change from float32's EPE."""
    max_flow = OmegaConf.load(FLOW_CONFIG_DIR / "flow_eval.yaml").max_flow  # the pairs flowrl-flow-eval judges
    data = load_pairs(dataset, expected_task=None, split="val", max_flow=max_flow)
    results = {}
    for variant in ["fp32", *[v for v in variants if v != "fp32"]]:
        torch._dynamo.reset()
        run = make_runner(net, variant)
        flows = [run(prepare(data.pairs[i:i + batch].float().div_(255), variant)) for i in range(0, len(data), batch)]
        results[variant] = flow_metrics(torch.cat(flows), data.flow)
    for variant, metrics in results.items():
        for key in ("epe", "epe_moving"):
            metrics[f"{key}_rel_change_vs_fp32"] = abs(metrics[key] / results["fp32"][key] - 1)
    return results


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 8, 16, 64])
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="torch intra-op thread counts to measure")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--repeats", type=int, default=5, help="timed repeats per cell (median and spread reported)")
    p.add_argument("--seconds", type=float, default=0.5, help="minimum duration of one repeat")
    p.add_argument("--warmup", type=int, default=2, help="untimed calls after the first one")
    p.add_argument("--in-channels", type=int, default=6, choices=[6, 12], help="6: 2D tasks, 12: 3D tasks")
    p.add_argument("--variant", default="code", choices=["code", "paper"], help="TinyFlowNet architecture variant")
    p.add_argument("--checkpoint", type=Path, default=None, help="a save_tinyflownet file (default: random init)")
    p.add_argument("--dataset", type=Path, default=None, help="with --checkpoint: EPE of each variant on its val split")
    p.add_argument("--seed", type=int, default=0, help="seed of the random weights and of the input pairs")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "flow.json")
    return p.parse_args(argv)


def main(argv=None) -> dict:
    args = parse_args(argv)
    if args.checkpoint is not None:
        net = load_tinyflownet(args.checkpoint, expected_in_channels=args.in_channels).net
    else:
        net = TinyFlowNet(args.in_channels, args.variant, generator=torch.Generator().manual_seed(args.seed)).eval()
    flops = count_flops(net)
    auto, why = precision_choice("auto")
    print(f"precision=auto (what FlowTransform, flowrl-flow-eval and the agents run) is {auto} here: {why}; "
          f"native bf16: {native_bf16()}, CPU capability {torch.backends.cpu.get_cpu_capability()}")
    print(f"FLOPs per pair: {flops / 1e9:.4f} GFLOP counted from layer shapes "
          f"(expected {EXPECTED_GFLOP_2D} GFLOP for the 2D net by hand)")

    torch.set_num_threads(1)
    fast = [v for v in args.variants if v != "fp32"]
    errors = relative_errors(net, fast, batch=16, seed=args.seed + 1)

    rows = []
    header = (f"{'threads':>7} {'variant':<22} {'batch':>5} {'pairs/s':>8} {'min':>8} {'max':>8} {'GFLOP/s':>8} "
              f"{'pairs/cpu-s':>9} {'1st call s':>10} {'load':>5}")
    print(header)
    for threads in args.threads:
        torch.set_num_threads(threads)
        for variant in args.variants:
            torch._dynamo.reset()
            run = make_runner(net, variant)
            for batch in args.batches:
                pair = prepare(fixed_pairs(args.in_channels, batch, args.seed + 2), variant)
                rates, cpu_rates, first_s = time_variant(run, pair, args.repeats, args.seconds, args.warmup)
                med = statistics.median(rates)
                row = {"threads": threads, "variant": variant, "batch": batch, "pairs_per_s_median": med,
                       "pairs_per_s_min": min(rates), "pairs_per_s_max": max(rates), "pairs_per_s_repeats": rates,
                       "gflop_per_s_median": med * flops / 1e9, "pairs_per_cpu_s_median": statistics.median(cpu_rates),
                       "first_call_s": first_s, "loadavg_1min": os.getloadavg()[0]}
                rows.append(row)
                print(f"{threads:>7} {variant:<22} {batch:>5} {med:>8.1f} {min(rates):>8.1f} {max(rates):>8.1f} "
                      f"{row['gflop_per_s_median']:>8.1f} {row['pairs_per_cpu_s_median']:>9.1f} {first_s:>10.2f} "
                      f"{row['loadavg_1min']:>5.1f}", flush=True)

    print("\nrelative error vs eager float32 (batch 16, fixed random pairs):")
    for variant, err in errors.items():
        print(f"  {variant:<22} {err:.2e} {'safe' if err <= MAX_SAFE_REL_ERROR else 'UNSAFE'}")

    epes = validation_epe(net, args.variants, args.dataset) if args.checkpoint and args.dataset else {}
    if epes:
        print(f"\nEPE on the held-out pairs of {args.dataset} (px; relative change from float32):")
        for variant, m in epes.items():
            print(f"  {variant:<22} all {m['epe']:.4f} ({m['epe_rel_change_vs_fp32']:.2%})  moving "
                  f"{m['epe_moving']:.4f} ({m['epe_moving_rel_change_vs_fp32']:.2%})  zero-flow moving "
                  f"{m['epe_zero_moving']:.4f}")
    print("\nmatmul ceiling (best of 3, 1024x1024): what no convolution kernel can beat")
    ceilings = {}
    for threads in args.threads:
        ceilings[threads] = gemm_ceiling(threads)
        print(f"  {threads} thread(s): float32 {ceilings[threads]['fp32']:.0f} GFLOP/s, bf16 "
              f"{ceilings[threads]['bf16']:.0f} GFLOP/s -> at most {ceilings[threads]['bf16'] / (flops / 1e9):.0f} "
              f"pairs/s in bf16 (400 pairs/s needs {400 * flops / 1e9:.0f} GFLOP/s)")
    safe = {"fp32"} | {v for v, e in errors.items() if e <= MAX_SAFE_REL_ERROR}
    at_rl = [r for r in rows if r["batch"] == RL_BATCH and r["variant"] in safe]
    best = max(at_rl, key=lambda r: r["pairs_per_s_median"]) if at_rl else None
    # Under other load the wall rate ranks by luck; the CPU rate is the steadier ranking on a shared machine.
    best_cpu = max(at_rl, key=lambda r: r["pairs_per_cpu_s_median"]) if at_rl else None
    if best is not None:
        print(f"\nfastest safe variant at batch {RL_BATCH}: {best['variant']} with {best['threads']} thread(s), "
              f"{best['pairs_per_s_median']:.0f} pairs/s (spread {best['pairs_per_s_min']:.0f}-"
              f"{best['pairs_per_s_max']:.0f}); target >= 400")
        print(f"fastest safe by pairs per CPU second: {best_cpu['variant']} with {best_cpu['threads']} thread(s), "
              f"{best_cpu['pairs_per_cpu_s_median']:.0f} pairs/cpu-s ({best_cpu['pairs_per_s_median']:.0f} pairs/s)")

    result = {
        "command": " ".join(["python", sys.argv[0]] + (sys.argv[1:] if argv is None else list(argv))),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"), "cpu_count": os.cpu_count(),
        "torch": torch.__version__, "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "native_bf16": native_bf16(), "precision_auto": {"resolves_to": auto, "why": why},
        "machine": platform.machine(), "processor": platform.processor(),
        "net": {"in_channels": net.in_channels, "variant": net.variant,
                "weights": str(args.checkpoint) if args.checkpoint else f"random init, seed {args.seed}"},
        "settings": {k: getattr(args, k) for k in ("batches", "threads", "variants", "repeats", "seconds", "warmup")},
        "gflop_per_pair": flops / 1e9, "expected_gflop_per_pair_2d": EXPECTED_GFLOP_2D,
        "relative_error_vs_fp32": errors, "max_safe_relative_error": MAX_SAFE_REL_ERROR,
        "gemm_ceiling_gflop_per_s": ceilings, "validation_epe": epes, "dataset": str(args.dataset) if args.dataset else None,
        "fastest_safe_at_rl_batch": best, "fastest_safe_at_rl_batch_by_cpu_rate": best_cpu, "rows": rows,
    }
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
