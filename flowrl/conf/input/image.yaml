# The current image only (paper: "Image").
name: image
env_kwargs: {}        # what the env must emit for this input
transforms: []        # applied after state normalisation, in order
agent:                # make_actor_critic keyword arguments
  image_keys: [pixels]
