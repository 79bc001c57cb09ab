# @package _global_
# Paper Fig. 3 (§4.1): standard control from pixels, Hopper / Swimmer / Walker x image / stack / diff / flow,
# 8 seeds per condition as the paper trains them, 20M frames each: 96 runs.
#   flowrl-train -m experiment=fig3_standard                                                  # one run after another
#   flowrl-train -m experiment=fig3_standard hydra/launcher=joblib hydra.launcher.n_jobs=8   # 8 local runs at a time
#   flowrl-train -m experiment=fig3_standard hydra/launcher=slurm                            # one SLURM job per run
#   flowrl-plot sweep_dir=multirun/fig3_standard
# input=flow needs a TinyFlowNet per task: flowrl-flow-data task=hopper && flowrl-flow-train task=hopper (and swimmer,
# walker). The frame gap is the authors' code value (t-3 for all three, flowrl/conf/env/*.yaml); the paper's text says t-1
# (t-4 for Walker). Relaunching the same command continues unfinished runs from their checkpoints.
resume: true

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/fig3_standard
  sweeper:
    params:
      env: hopper,swimmer,walker
      input: image,stack,diff,flow
      seed: range(8)
