# The deep residual perception as the authors' code builds it (32/64 channels, ~823k parameters in 2D).
perception: residual
# Perception CNN arithmetic: float32 (the code's) | bf16 (CPU bf16 autocast, channels-last) | auto (bf16 where
# the CPU has native bf16 units, ~14% faster PPO updates; float32 elsewhere).
precision: auto
