# The paper's perception trunk (Table S1): Nature CNN without its FC 512.
# perception: the network's name (run names, plots and the run's identity use it). network: how the agent builds
# it, called with (in_channels, height=, width=, generator=); a new network is a module plus a file like this one.
perception: nature
network:
  _target_: flowrl.modules.NatureCNN
  _partial_: true
# Perception CNN arithmetic: float32 (the code's) | bf16 (CPU bf16 autocast, channels-last) | auto (bf16 where
# the CPU has native bf16 units, ~14% faster PPO updates; float32 elsewhere).
precision: auto
