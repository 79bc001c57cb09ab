# flowrl-eval: a trained run's agent against random policies on the same episodes (Welch's t-test on the score).
#   flowrl-eval run_dir=outputs/train/chaser2d-diff-s0
#   flowrl-eval run_dir=outputs/train/chaser2d-diff-s0 episodes=64 policies=[agent,uniform]
defaults:
  - override hydra/job_logging: stdout   # no log file in the working directory
  - _self_

run_dir: ???
episodes: 32           # paired episodes per policy (all instances of one batched env)
seed: 2000003          # env and sampling seed; differs from the run's training and periodic-eval seeds
policies: [agent, agent_sampled, uniform, untrained]   # the first is the reference of the t-tests
threads: 1
gl_threads: 0
out: ${run_dir}/eval.json

hydra:
  run:
    dir: .
  output_subdir: null
