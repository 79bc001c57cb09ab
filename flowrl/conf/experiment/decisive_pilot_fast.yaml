# @package _global_
# The second stage of the decisive comparison's pilot (docs/results/decisive/pilot_fast/): the ball at 0.5 m/s,
# twice the first stage's speed. At 0.25 m/s the image agent learned about as fast as the image-difference agent,
# so that speed cannot show whether motion inputs help; the paper's speed experiment (Fig. 6) predicts a larger
# advantage for them at higher speeds. Frame gap 1 (the paper uses gap 2 only at 0.25 m/s); everything else as the
# first stage (2,048,000 frames, lr 5e-4). Pilot seed 0; pilot seeds are never reused by the final runs.
#   flowrl-train -m experiment=decisive_pilot_fast                                                 # one run after another
#   flowrl-train -m experiment=decisive_pilot_fast hydra/launcher=joblib hydra.launcher.n_jobs=2   # two at a time
#   flowrl-plot sweep_dir=docs/results/decisive/pilot_fast figure=decisive_pilot_fast
# Relaunching the same command continues unfinished runs from their checkpoints; add
# hydra.sweep.dir=docs/results/decisive/pilot_fast to continue the committed runs where they are.
defaults:
  - cpu_learning

env:
  frame_gap: 1
  kwargs:
    target_velocity: 0.5
resume: true

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/decisive_pilot_fast
  sweeper:
    params:
      input: diff,flow_gt,image
      seed: "0"
