# [flow, image]: a frozen, pretrained TinyFlowNet (flowrl's shipped net for the task, or checkpoint=<path>).
name: flow
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.FlowTransform
    task: ${env.name}
    with_image: true
    frame_gap: ${env.frame_gap}
    precision: auto     # bf16 + channels-last on a CPU with native bf16 units (AVX512-BF16/AMX), else float32
    device: ${device}   # where TinyFlowNet runs: the run's device (cuda runs it on the GPU)
agent:
  image_keys: [flow_image]
