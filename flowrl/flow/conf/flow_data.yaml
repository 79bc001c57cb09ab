# Teacher flow dataset for one task (paper supplement "Training TinyFlowNet details").
#   flowrl-flow-data task=chaser2d                      # 20,000 pairs with exact (simulator) flow
#   flowrl-flow-data task=catcher2d teacher=classical   # OpenCV DIS on 512x512 renders, also stores exact flow
defaults:
  - override hydra/job_logging: stdout   # no log file in the working directory
  - _self_

task: chaser2d
teacher: gt            # gt | classical
pairs: 20000
frame_gap: null        # null: the task's default (the lag the authors' RL code used)
seed: 0
batch: 8               # episodes rendered at once (one batched env)
env_kwargs: {}         # overrides of the task's FLOW_DATASET_KWARGS (e.g. {target_velocity: 0.25})
out: data/flow/${task}_${teacher}.h5
overwrite: false

hydra:
  run:
    dir: .
  output_subdir: null
