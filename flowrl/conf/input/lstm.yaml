# The current image with a 64-unit LSTM in place of the middle FC (the code's lstm_cnn policy).
name: lstm
env_kwargs: {}
transforms: []
agent:
  image_keys: [pixels]
  lstm: true
# The value loss this input trains with in the paper-figure sweeps (conf/experiment/fig5_dynamic.yaml and
# fig6_speed.yaml): the paper's LSTM curves come from the authors' all-pairs loss (docs/fidelity.md PPO6).
# A plain run uses ppo.value_loss (per_sample by default).
figure_value_loss: all_pairs
