# Train TinyFlowNet on a teacher dataset (paper supplement).
#   flowrl-flow-data task=chaser2d && flowrl-flow-train task=chaser2d                  # the code's 600k-step schedule
#   flowrl-flow-train task=chaser2d schedule=cpu                                      # the CPU preset (shipped nets)
defaults:
  - _self_               # first, so a schedule preset may also set the loss and precision below
  - schedule: code
  - override hydra/job_logging: stdout   # no log file in the working directory

task: chaser2d
dataset: data/flow/${task}_gt.h5
variant: code          # code | paper (Table S3: no upsampled flow into the last layer)
batch_size: 8
max_flow: 20           # px: pairs whose exact flow is longer anywhere cross a teleport (a respawn) and are left out
loss_weighting: code  # code (mean over all pixels) | balanced (static and moving pixels weighted equally)
precision: float32     # bf16: forward under bf16 autocast, channels-last (~3x faster on CPUs with bf16 units,
                       # ~14x slower without); auto: bf16 only where the CPU has them
seed: 0
threads: 1             # torch threads; 1 on a shared 2-core CPU (two threads next to any other job run ~30x slower)
val_every: 5000
checkpoint_every: 5000
loggers: [csv]         # add wandb for offline wandb runs
resume: true
out_dir: outputs/flow/${task}

hydra:
  run:
    dir: .
  output_subdir: null
