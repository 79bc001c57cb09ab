# @package _global_
# The README's CPU run: Chaser2d + image difference, 204,800 frames (200 PPO updates; the paper's runs are 100x
# longer), ~13 minutes on 2 cores (README "Set up"). CPU-scale change: lr 5e-4 instead of the code's 1e-4, so that
# the shaped return rises within the budget (bench/README.md "Learning on a CPU"); everything else is the
# code's PPO.
#   flowrl-train env=chaser2d input=diff experiment=cpu_quick && flowrl-plot sweep_dir=outputs/train/chaser2d-diff-s0
total_frames: 204800
ppo:
  lr: 5.0e-4
eval:
  every_frames: 51200
  episodes: 4
checkpoint_every_frames: 51200
