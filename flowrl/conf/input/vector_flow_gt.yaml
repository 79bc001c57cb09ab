# Image only, with the exact flow summarised after the state (the ground truth of vector_flow, paper Fig. S4).
name: vector_flow_gt
env_kwargs: {gt_flow: true}
transforms:
  - _target_: flowrl.transforms.GroundTruthFlowTransform
    with_image: false
  - _target_: flowrl.transforms.FlowVectorTransform
agent:
  image_keys: [pixels]
