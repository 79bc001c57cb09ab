# The paper's perception trunk (Table S1): Nature CNN without its FC 512.
perception: nature
# Perception CNN arithmetic: float32 (the code's) | bf16 (CPU bf16 autocast, channels-last) | auto (bf16 where
# the CPU has native bf16 units, ~14% faster PPO updates; float32 elsewhere).
precision: auto
