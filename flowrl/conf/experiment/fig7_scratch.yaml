# @package _global_
# Paper Fig. 7 (§4.3): learning motion features with RL alone on six tasks (the Fig. 5 four plus Chaser2d with
# multi-texture and KeepUp3d with high motion penalty): a frozen pretrained TinyFlowNet (input=flow), a TinyFlowNet
# trained from scratch by PPO (input=flow_scratch), and the deep residual net (model=residual, the code's 32/64
# channels, about as many parameters as TinyFlowNet + the RL net) on the image stack and the image difference.
# 3 seeds, 20M frames each. The residual net pairs with other inputs than TinyFlowNet does, so the figure takes two
# commands into the same sweep directory (72 runs in all):
#   flowrl-train -m experiment=fig7_scratch                                    # flow, flow_scratch (Nature CNN)
#   flowrl-train -m experiment=fig7_scratch input=stack,diff model=residual    # ResNet + stack, ResNet + diff
#   flowrl-plot sweep_dir=multirun/fig7_scratch
# Add hydra/launcher=joblib or hydra/launcher=slurm to either command to run in parallel (docs/experiments.md).
# input=flow needs a TinyFlowNet per task (flowrl-flow-data / flowrl-flow-train task=<task>).
run_name: ${env.name}-${input.name}-${model.perception}-s${seed}   # one run dir per architecture
resume: true

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/fig7_scratch
  sweeper:
    params:
      env: chaser2d,catcher2d,catcher3d,keepup3d,chaser2d_multitexture,keepup3d_high_penalty
      input: flow,flow_scratch
      seed: range(3)
