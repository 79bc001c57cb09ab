#!/usr/bin/env bash
# The GPU path in one short run (a few minutes on one GPU): a 50k-frame flowrl-train on device=cuda with the
# TinyFlowNet flow input, then FlowTransform on CUDA against the CPU on the same pairs and TinyFlowNet pairs/s at
# batch 8 and 64 beside the paper's 1,800 (bench/gpu_flow.py). Run from the repository root on a CUDA machine:
#   bench/gpu_smoke.sh [OUT_DIR]        # default: outputs/gpu_smoke
# Writes OUT_DIR/train (the run), bench/results/gpu_flow.json and OUT_DIR/summary.txt; exits non-zero on any failure.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-outputs/gpu_smoke}
export MUJOCO_GL=${MUJOCO_GL:-egl} WANDB_MODE=${WANDB_MODE:-offline}
python -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 'no CUDA device: torch.cuda.is_available() is False')"
mkdir -p "$out"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$out/summary.txt"
start=$(date +%s)
flowrl-train env=chaser2d input=flow device=cuda total_frames=50176 eval.every_frames=25088 eval.episodes=2 \
  checkpoint_every_frames=25088 hydra.run.dir="$out/train" run_name=gpu_smoke 2>&1 | tail -3 | tee -a "$out/summary.txt"
echo "flowrl-train device=cuda 50,176 frames: $(( $(date +%s) - start )) s wall" | tee -a "$out/summary.txt"
test -s "$out/train/checkpoint.pt"
python bench/gpu_flow.py --repeats 5 | tee -a "$out/summary.txt"
echo "gpu smoke: OK ($out/summary.txt)"
