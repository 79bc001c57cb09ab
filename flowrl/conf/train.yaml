# flowrl-train: PPO from pixels on one task with one of the paper's input representations.
#   flowrl-train env=chaser2d input=diff                    # the paper's run (20M frames)
#   flowrl-train env=chaser2d input=flow_gt debug=cpu       # a few-minute CPU run
#   flowrl-train -m env=chaser2d,catcher2d input=image,stack,diff seed=0,1,2
defaults:
  - env: chaser2d
  - input: image
  - model: nature
  - ppo
  - logger: csv
  - _self_
  - experiment: null
  - debug: null
  - override hydra/job_logging: stdout   # log lines go to the console; no empty train.log in the run directory

seed: 0
device: cpu
threads: 1            # torch threads in this process (2-core machines: 1 leaves a core to rendering)
gl_threads: 0         # LP_NUM_THREADS for Mesa's software GL (llvmpipe): 0 rasterises in the calling thread,
                      # ~5% faster on 2 cores; null keeps Mesa's default (a thread per core), better on big nodes
total_frames: 20000000   # the code ran int(2e7 * 1.01); 20M as the paper reports
eval:
  every_frames: 500000
  episodes: 4         # one batched eval env, one episode each, deterministic policy (the Gaussian mean); 0: no eval
  video: true         # GIF of episode 0: the agent's view beside its motion input
checkpoint_every_frames: 100000
resume: false         # continue the run in hydra.run.dir from its checkpoint.pt
run_name: ${env.name}-${input.name}-s${seed}

hydra:
  output_subdir: null   # flowrl-train records a run's first launch in .hydra/ itself: no later launch rewrites it
  callbacks:
    validate_config:    # checks the composed config before Hydra creates the run directory
      _target_: flowrl.config_check.ValidateConfigCallback
  job:
    chdir: false
  run:
    dir: outputs/train/${run_name}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${run_name}
