# [exact flow, image]: the simulator's ground-truth backward flow in place of TinyFlowNet's (paper Fig. S4).
name: flow_gt
env_kwargs: {gt_flow: true}
transforms:
  - _target_: flowrl.transforms.GroundTruthFlowTransform
    with_image: true
agent:
  image_keys: [flow_image]
