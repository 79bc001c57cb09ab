# Image only, with TinyFlowNet's flow summarised (signed mean of the 6 largest values per channel) after the state.
name: vector_flow
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.FlowTransform
    task: ${env.name}
    frame_gap: ${env.frame_gap}
    precision: auto     # bf16 + channels-last on a CPU with native bf16 units (AVX512-BF16/AMX), else float32
    device: ${device}   # where TinyFlowNet runs: the run's device (cuda runs it on the GPU)
  - _target_: flowrl.transforms.FlowVectorTransform
agent:
  image_keys: [pixels]
