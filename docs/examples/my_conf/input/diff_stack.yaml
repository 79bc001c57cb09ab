# The frame difference and the image stack side by side: a new input mode defined outside flowrl.
name: diff_stack
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.FrameDiffTransform
    frame_gap: ${env.frame_gap}
  - _target_: flowrl.transforms.FrameStackTransform
    frame_gap: ${env.frame_gap}
agent:
  image_keys: [pixels_diff, pixels_stack]
