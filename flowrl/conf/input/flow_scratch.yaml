# [flow, image] from a TinyFlowNet inside the agent, trained from scratch by the PPO loss (paper §4.4).
# Its TinyFlowNet runs in model.precision, with the perception CNN (auto: bf16 only on a CPU with native bf16 units).
name: flow_scratch
env_kwargs: {prev_pixels: true}
transforms: []
agent:
  image_keys: [pixels]
  flow_from_scratch: true
  flow_pair_keys: [pixels_prev, pixels]
