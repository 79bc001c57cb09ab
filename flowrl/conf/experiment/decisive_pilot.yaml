# @package _global_
# The pilot of the decisive comparison (docs/results/decisive/pilot/): experiment=cpu_learning's setting (Chaser2d,
# ball at 0.25 m/s, frame gap 2, 2,048,000 frames, lr 5e-4) for the image, image-stack and exact-flow inputs, one
# seed (0); the image difference's pilot runs are the two in docs/results/learning/ (the same setting). Pilot seeds
# are never reused by the final runs.
#   flowrl-train -m experiment=decisive_pilot                                                 # one run after another
#   flowrl-train -m experiment=decisive_pilot hydra/launcher=joblib hydra.launcher.n_jobs=2   # two at a time
#   flowrl-plot sweep_dir=docs/results/decisive/pilot
# Relaunching the same command continues unfinished runs from their checkpoints; add
# hydra.sweep.dir=docs/results/decisive/pilot to continue the committed runs where they are.
defaults:
  - cpu_learning

resume: true

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/decisive_pilot
  sweeper:
    params:
      input: image,stack,flow_gt
      seed: "0"
