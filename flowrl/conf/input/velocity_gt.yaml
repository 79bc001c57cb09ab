# Image only, with the dynamic object's true velocity (m/s) appended to the state (paper Fig. S4).
name: velocity_gt
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.TargetVelocityTransform
agent:
  image_keys: [pixels]
