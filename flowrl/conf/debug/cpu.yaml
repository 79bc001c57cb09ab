# @package _global_
# A tiny run that finishes in a few minutes on a 2-core CPU (smoke tests, debugging).
total_frames: 4096
ppo:
  num_envs: 4
  steps_per_env: 64
eval:
  every_frames: 2048
  episodes: 2
checkpoint_every_frames: 2048
hydra:
  run:
    dir: outputs/debug/${run_name}   # its own directory: a debug run never blocks the real run of its task and input
