# @package _global_
# The README's CPU run: Chaser2d + image difference, 204,800 frames (200 PPO updates; the paper's runs are 100x
# longer), ~13 minutes at the ~250 frames/s measured on a 2-core machine. CPU-scale change: lr 5e-4 instead of the
# code's 1e-4 (the shaped return then rises within the budget: 50 -> 92 per episode against 45 -> 69 at 1e-4;
# README "Training"); everything else is the code's PPO.
#   flowrl-train env=chaser2d input=diff experiment=cpu_quick && flowrl-plot sweep_dir=outputs/train/chaser2d-diff-s0
total_frames: 204800
ppo:
  lr: 5.0e-4
eval:
  every_frames: 51200
  episodes: 4
checkpoint_every_frames: 51200
