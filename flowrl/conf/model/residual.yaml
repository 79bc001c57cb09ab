# The deep residual perception as the authors' code builds it (32/64 channels, ~823k parameters in 2D).
# perception: the network's name (run names, plots and the run's identity use it). network: how the agent builds
# it, called with (in_channels, height=, width=, generator=).
perception: residual
network:
  _target_: flowrl.modules.ResidualCNN
  _partial_: true
  variant: code
# Perception CNN arithmetic: float32 (the code's) | bf16 (CPU bf16 autocast, channels-last) | auto (bf16 where
# the CPU has native bf16 units, ~14% faster PPO updates; float32 elsewhere).
precision: auto
