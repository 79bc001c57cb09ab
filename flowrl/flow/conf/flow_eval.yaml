# Evaluate a TinyFlowNet on a dataset's held-out pairs (EPE all / moving pixels vs zero flow) and draw its flow.
#   flowrl-flow-eval task=chaser2d
defaults:
  - override hydra/job_logging: stdout   # no log file in the working directory
  - _self_

task: chaser2d
checkpoint: outputs/flow/${task}/tinyflownet.pt
dataset: data/flow/${task}_gt.h5
split: val
panels: 4
precision: auto        # auto: bf16 only on a CPU with native bf16 units (as FlowTransform runs), else float32
max_flow: 20           # px: leave out pairs across a teleport, as flowrl-flow-train does (null: every pair)
out_dir: outputs/flow/${task}/eval

hydra:
  run:
    dir: .
  output_subdir: null
