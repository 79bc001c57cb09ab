backends: [csv]
wandb: {}
