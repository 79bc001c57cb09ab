# @package _global_
# The CPU-scale reproduction of docs/results/: Chaser2d and Catcher2d x image / image stack / image
# difference / exact flow / TinyFlowNet flow x 3 seeds, 32,768 frames each (32 PPO updates; the paper's Fig. 5
# runs are 610x longer), 30 runs. On a 2-core machine, one run at a time takes ~1.5 h (TinyFlowNet runs are the
# slow ones: one net forward per env step):
#   flowrl-train -m experiment=cpu_repro                                                   # one run after another
#   flowrl-train -m experiment=cpu_repro hydra/launcher=joblib hydra.launcher.n_jobs=2    # two at a time
#   flowrl-plot sweep_dir=multirun/cpu_repro out=docs/results
# input=flow needs the shipped TinyFlowNets of both tasks (flowrl/checkpoints/). Relaunching continues unfinished runs.
# CPU-scale change, as experiment=cpu_quick: lr 5e-4 for every input (the code's 1e-4 barely moves the policy in
# 32 updates); everything else is the code's PPO.
total_frames: 32768
ppo:
  lr: 5.0e-4
eval:
  episodes: 0             # the curves are the training episodes' scores (8 episodes per 2048 frames)
checkpoint_every_frames: 16384
resume: true

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/cpu_repro
  sweeper:
    params:
      env: chaser2d,catcher2d
      input: image,stack,diff,flow_gt,flow
      seed: range(3)
