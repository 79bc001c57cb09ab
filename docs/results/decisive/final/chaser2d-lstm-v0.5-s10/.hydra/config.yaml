env:
  name: chaser2d
  frame_gap: 1
  kwargs:
    target_velocity: 0.5
input:
  name: lstm
  env_kwargs: {}
  transforms: []
  agent:
    image_keys:
    - pixels
    lstm: true
  figure_value_loss: all_pairs
model:
  perception: nature
  network:
    _target_: flowrl.modules.NatureCNN
    _partial_: true
  precision: float32
ppo:
  num_envs: 8
  steps_per_env: 128
  minibatches: 4
  epochs: 2
  lr: 0.0005
  adam_eps: 1.0e-05
  max_grad_norm: 0.5
  gamma: 0.99
  lmbda: 0.95
  clip_epsilon: 0.2
  critic_coeff: 0.25
  clip_value: 0.2
  code_advantage_norm: true
  value_loss: ${oc.select:input.figure_value_loss,per_sample}
  bootstrap_truncation: false
  values_from_rollout: true
  normalize_state: true
  scale_reward: true
logger:
  backends:
  - csv
  wandb: {}
seed: 10
device: cpu
threads: 1
gl_threads: 0
total_frames: 2048000
eval:
  every_frames: 204800
  episodes: 4
  video: true
checkpoint_every_frames: 51200
resume: true
run_name: ${env.name}-${input.name}-v${env.kwargs.target_velocity}-s${seed}
