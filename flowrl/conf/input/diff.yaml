# Image difference [current, previous - current] / 255 (the code's --diff_frames).
name: diff
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.FrameDiffTransform
    frame_gap: ${env.frame_gap}
agent:
  image_keys: [pixels_diff]
