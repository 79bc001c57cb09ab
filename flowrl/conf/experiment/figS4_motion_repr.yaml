# @package _global_
# Paper Fig. S4 (§4.2, "Analysis of motion representations"): image flow (TinyFlowNet) against vector flow (the mean
# of its 6 largest values per channel, appended to the state) and their ground truths: the simulator's exact flow
# (flow_gt), the exact flow summarised like vector flow (vector_flow_gt) and the object's true velocity (velocity_gt,
# the paper's ground-truth velocity vector), on the four dynamic tasks, 3 seeds, 20M frames each: 60 runs. The paper
# has pixel ground-truth flow for the 2D tasks only; flowrl's exact flow covers the 3D tasks too.
#   flowrl-train -m experiment=figS4_motion_repr                                                 # one after another
#   flowrl-train -m experiment=figS4_motion_repr hydra/launcher=joblib hydra.launcher.n_jobs=8  # 8 at a time
#   flowrl-train -m experiment=figS4_motion_repr hydra/launcher=slurm                           # SLURM
#   flowrl-plot sweep_dir=multirun/figS4_motion_repr
# input=flow and input=vector_flow need a TinyFlowNet per task (flowrl-flow-data / flowrl-flow-train task=<task>).
resume: true

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/figS4_motion_repr
  sweeper:
    params:
      env: chaser2d,catcher2d,catcher3d,keepup3d
      input: flow,flow_gt,vector_flow,vector_flow_gt,velocity_gt
      seed: range(3)
