# [flow, image]: a frozen, pretrained TinyFlowNet (flowrl's shipped net for the task, or checkpoint=<path>).
name: flow
env_kwargs: {}
transforms:
  - _target_: flowrl.transforms.FlowTransform
    task: ${env.name}
    with_image: true
    frame_gap: ${env.frame_gap}
agent:
  image_keys: [flow_image]
