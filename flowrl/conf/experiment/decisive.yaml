# @package _global_
# The decisive comparison (docs/results/decisive/PLAN.md, written before these runs): Chaser2d with the ball at
# 0.5 m/s and frame gap 1 (the speed the pilot's pre-registered rule chose), 2,048,000 frames, lr 5e-4,
# everything else the authors' PPO; image, image stack, image difference and exact flow on the fresh seeds 10-14,
# seed by seed (pilot seeds 0 and 1 are never used here). flowrl-compare tests them with plan.yaml.
#   flowrl-train -m experiment=decisive                                                       # all 20 runs, one after another
#   flowrl-train -m experiment=decisive input=lstm,lstm_per_sample                            # indicative: the two LSTM agents
#   flowrl-train -m experiment=decisive input=flow                                            # indicative: TinyFlowNet flow
# On two cores, split the inputs between two such commands, one per core (input=image,flow_gt and input=stack,diff).
#   flowrl-plot sweep_dir=docs/results/decisive/final figure=decisive
# The committed runs live in docs/results/decisive/final: add hydra.sweep.dir=docs/results/decisive/final to continue
# them; relaunching continues unfinished runs from their checkpoints and skips finished ones.
defaults:
  - cpu_learning

env:
  frame_gap: 1
  kwargs:
    target_velocity: 0.5
resume: true
model:
  precision: float32   # the same arithmetic on every machine the campaign runs on (auto would pick bf16 on some)
ppo:
  # input=lstm trains with the authors' all-pairs value loss, lstm_per_sample with the per-sample one; the
  # feed-forward inputs are per-sample (docs/fidelity.md PPO6)
  value_loss: ${oc.select:input.figure_value_loss,per_sample}

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/decisive
  sweeper:
    params:
      seed: 10,11,12,13,14   # first: the sweep runs seed by seed, so an early stop leaves whole seeds
      input: image,stack,diff,flow_gt
