# @package _global_
# Evidence of learning on a CPU (README "Learning on a CPU"): Chaser2d with the image-difference input and the ball
# at 0.25 m/s, the slowest speed of the paper's speed experiment (§4.2), so that the fingertip can stay within the
# 17.3 mm scoring radius once it follows the ball (5 mm per step instead of 20). As the supplement does at that speed,
# the previous frame is two steps back (frame gap 2). 2,048,000 frames (~1 h 50 min at ~310 frames/s on one core), the
# CPU-scale lr of cpu_quick; everything else is the code's PPO.
#   flowrl-train experiment=cpu_learning && flowrl-eval run_dir=outputs/train/chaser2d-diff-v0.25-s0
defaults:
  - override /env: chaser2d
  - override /input: diff

env:
  frame_gap: 2
  kwargs:
    target_velocity: 0.25
total_frames: 2048000
ppo:
  lr: 5.0e-4
eval:
  every_frames: 204800
  episodes: 4
checkpoint_every_frames: 51200
run_name: ${env.name}-${input.name}-v${env.kwargs.target_velocity}-s${seed}
