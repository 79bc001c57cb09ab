# @package _global_
# The README's CPU run: 204,800 frames (200 PPO updates), ~13 minutes at the ~270 frames/s measured for
# Chaser2d + image difference on a 2-core machine.
#   flowrl-train env=chaser2d input=diff experiment=cpu_quick && flowrl-plot sweep_dir=outputs/train/chaser2d-diff-s0
total_frames: 204800
eval:
  every_frames: 51200
  episodes: 4
checkpoint_every_frames: 51200
