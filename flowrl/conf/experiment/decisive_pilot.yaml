# @package _global_
# The pilot of the decisive comparison (docs/results/decisive/pilot/): experiment=cpu_learning's setting (Chaser2d,
# ball at 0.25 m/s, frame gap 2, 2,048,000 frames, lr 5e-4) for the four inputs, one seed (0). Pilot seeds are never
# reused by the final runs. Two runs at a time on a 2-core machine, each with one torch thread:
#   flowrl-train -m experiment=decisive_pilot hydra/launcher=joblib hydra.launcher.n_jobs=2
#   flowrl-plot sweep_dir=docs/results/decisive/pilot
# Relaunching the same command continues unfinished runs from their checkpoints.
defaults:
  - cpu_learning

resume: true

hydra:
  mode: MULTIRUN
  sweep:
    dir: docs/results/decisive/pilot
  sweeper:
    params:
      input: image,stack,flow_gt   # diff: the two runs of experiment=cpu_learning (same setting), copied here
      seed: "0"
