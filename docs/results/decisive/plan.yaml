# The pre-registered analysis of the decisive comparison (PLAN.md holds the reasons; this file holds exactly its
# tables). flowrl-compare sweep_dir=docs/results/decisive/final plan=docs/results/decisive/plan.yaml out=docs/results/decisive/compare
setting:                       # every run must have exactly these settings
  env.name: chaser2d
  env.kwargs.target_velocity: 0.5
  env.frame_gap: 1
  total_frames: 2048000
  model.perception: nature
  model.precision: float32
  threads: 1
  ppo.lr: 0.0005
  ppo.num_envs: 8
  ppo.steps_per_env: 128
  ppo.minibatches: 4
  ppo.epochs: 2
seeds: [10, 11, 12, 13, 14]    # fresh: the pilot used seeds 0 and 1
alpha: 0.05
metric: eval_score             # flowrl-eval's deterministic agent, 32 episodes, at the final checkpoint
secondary: train_score_last
last_fraction: 0.1
min_seeds: 3
episodes: 32
eval_seed: 2000003             # flowrl-eval's default seed, which no training run uses
comparisons:                   # the confirmatory family (one Holm correction)
  - {id: "flow_gt > image", claim: 1, a: flow_gt, b: image}
  - {id: "flow_gt > stack", claim: 1, a: flow_gt, b: stack}
  - {id: "diff > 0.8 x stack", claim: 2, a: diff, b: stack, margin: 0.8}
  - {id: "diff > 0.8 x flow_gt", claim: 3, a: diff, b: flow_gt, margin: 0.8}
indicative:                    # its own Holm correction, never a verdict
  - {id: "flow_gt > lstm", claim: 1, a: flow_gt, b: lstm}
  - {id: "flow_gt > lstm_per_sample", claim: 1, a: flow_gt, b: lstm_per_sample}
  - {id: "flow_gt > flow", claim: 5, a: flow_gt, b: flow}
claims:
  1: "On tasks with moving objects, the flow agent beats the image, image-stack and LSTM agents (tested with exact flow; the LSTM part is indicative)"
  2: "The image difference matches or beats the image stack (here: Chaser2d only)"
  3: "On 2D Chaser the image difference nearly matches flow (tested against exact flow)"
  5: "Exact flow does at least as well as TinyFlowNet flow (indicative only)"
