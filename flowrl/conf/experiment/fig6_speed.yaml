# @package _global_
# Paper Fig. 6 (§4.2, "Varying the target speed"): Catcher2d with the ball at several speeds x the Fig. 5 inputs,
# 3 seeds, 20M frames each. The paper's speeds start at 0.25 m/s (supplement); the code does not record the others
# We use 0.25, 0.5, 0.75 and 1.0 (the default): the 2D TinyFlowNets are trained on speeds from
# 0.4 to 1.0, and at 0.25 the supplement takes the previous frame two steps back (frame gap 2), which moves the ball
# as far per pair as speed 0.5 does. That one speed needs its own frame gap, so the figure takes two commands into
# the same sweep directory (84 runs in all):
#   flowrl-train -m experiment=fig6_speed                                                 # 0.5, 0.75, 1.0 (gap 1)
#   flowrl-train -m experiment=fig6_speed env.kwargs.target_velocity=0.25 env.frame_gap=2  # 0.25 (gap 2)
#   flowrl-plot sweep_dir=multirun/fig6_speed                  # curves, final scores and score relative to flow
# Add hydra/launcher=joblib or hydra/launcher=slurm to either command to run in parallel (docs/experiments.md).
# The frame gap applies to every input (the authors' pre_state_dt), so stack and diff also look two steps back at
# 0.25. input=segmentation and input=flow need the Catcher2d TinyFlowNet (flowrl-flow-train task=catcher2d).
defaults:
  - override /env: catcher2d

env:
  kwargs:
    target_velocity: 1.0    # m/s; swept below
run_name: ${env.name}-${input.name}-v${env.kwargs.target_velocity}-s${seed}   # one run dir per speed
resume: true
ppo:
  # input=lstm trains with the authors' all-pairs value loss, as the paper's LSTM curves did; lstm_per_sample is the
  # same agent with the per-sample loss; every other input is feed-forward and per-sample (docs/fidelity.md PPO6)
  value_loss: ${oc.select:input.figure_value_loss,per_sample}

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/fig6_speed
  sweeper:
    params:
      env.kwargs.target_velocity: 0.5,0.75,1.0
      input: image,stack,diff,lstm,lstm_per_sample,segmentation,flow
      seed: range(3)
