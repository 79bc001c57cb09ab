# The current image with a 64-unit LSTM in place of the middle FC (the code's lstm_cnn policy).
name: lstm
env_kwargs: {}
transforms: []
agent:
  image_keys: [pixels]
  lstm: true
