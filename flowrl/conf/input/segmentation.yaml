# [motion mask, image]: TinyFlowNet's flow thresholded per component at |flow| > 0.1 (the code's "clip" net).
name: segmentation
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.FlowTransform
    task: ${env.name}
    frame_gap: ${env.frame_gap}
    precision: auto     # bf16 + channels-last on a CPU with native bf16 units (AVX512-BF16/AMX), else float32
    device: ${device}   # where TinyFlowNet runs: the run's device (cuda runs it on the GPU)
  - _target_: flowrl.transforms.MotionMaskTransform
    with_image: true
agent:
  image_keys: [motion_mask_image]
