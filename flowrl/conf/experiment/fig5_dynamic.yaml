# @package _global_
# Paper Fig. 5 (§4.2): the four tasks with moving objects x image / stack / diff / LSTM / segmentation / flow, and
# the LSTM with a per-sample value loss (lstm_per_sample, not in the paper; see ppo.value_loss below),
# 20M frames each. The paper gives no seed count for these tasks; 3 seeds: 84 runs.
#   flowrl-train -m experiment=fig5_dynamic                                                  # one run after another
#   flowrl-train -m experiment=fig5_dynamic hydra/launcher=joblib hydra.launcher.n_jobs=8   # 8 local runs at a time
#   flowrl-train -m experiment=fig5_dynamic hydra/launcher=slurm seed='range(8)'            # SLURM, 8 seeds
#   flowrl-plot sweep_dir=multirun/fig5_dynamic
# input=segmentation and input=flow need a TinyFlowNet per task (flowrl-flow-data / flowrl-flow-train task=<task>).
# Relaunching the same command continues unfinished runs from their checkpoints.
resume: true
ppo:
  # input=lstm trains with the authors' all-pairs value loss, as the paper's LSTM curves did; lstm_per_sample is the
  # same agent with the per-sample loss; every other input is feed-forward and per-sample (docs/fidelity.md PPO6)
  value_loss: ${oc.select:input.figure_value_loss,per_sample}

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/fig5_dynamic
  sweeper:
    params:
      env: chaser2d,catcher2d,catcher3d,keepup3d
      input: image,stack,diff,lstm,lstm_per_sample,segmentation,flow
      seed: range(3)
