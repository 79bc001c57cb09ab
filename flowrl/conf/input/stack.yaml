# Image stack [current, previous] / 255 (the code's --stack_frames; previous = frame_gap steps back).
name: stack
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.FrameStackTransform
    frame_gap: ${env.frame_gap}
agent:
  image_keys: [pixels_stack]
