# @package _global_
# PPO as the authors' code ran it (baselines ppo2 with run_mujoco_imvec's defaults).
ppo:
  num_envs: 8
  steps_per_env: 128     # nsteps: a batch is 8 x 128 = 1024 transitions
  minibatches: 4         # minibatch 256
  epochs: 2
  lr: 1.0e-4             # constant
  adam_eps: 1.0e-5
  max_grad_norm: 0.5
  gamma: 0.99
  lmbda: 0.95
  clip_epsilon: 0.2      # ratio and value clip, constant
  critic_coeff: 0.25     # vf_coef 0.5 x the code's 1/2 on the squared error
  clip_value: 0.2
  code_advantage_norm: true   # (A - mean) / (population std + 1e-8) per minibatch
  value_loss: per_sample      # V_i against R_i; all_pairs: every V_i against every R_j, the authors' LSTM loss
  bootstrap_truncation: false # the code treats time-outs as terminal; true bootstraps them
  values_from_rollout: true   # GAE reuses V(s) of the rollout (same advantages, faster: bench/README.md); false: re-run the critic
  normalize_state: true       # running mean/std of the robot vector (ImVecNormalize)
  scale_reward: true          # reward / std of a running discounted return
