# The LSTM agent of input=lstm trained with the per-sample value loss in the paper-figure sweeps: the corrected
# LSTM, a condition the paper does not have (docs/fidelity.md PPO6).
defaults:
  - lstm
  - _self_

name: lstm_per_sample
figure_value_loss: per_sample
