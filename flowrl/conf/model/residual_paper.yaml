# The deep residual perception as paper Table S2 prints it (64/128 channels).
# perception: the network's name (run names, plots and the run's identity use it). network: how the agent builds
# it, called with (in_channels, height=, width=, generator=).
perception: residual_paper
network:
  _target_: flowrl.modules.ResidualCNN
  _partial_: true
  variant: paper
# Perception CNN arithmetic: float32 (the code's) | bf16 (CPU bf16 autocast, channels-last) | auto (bf16 where
# the CPU has native bf16 units, ~14% faster PPO updates; float32 elsewhere).
precision: auto
