# wandb offline by default: no account or network needed; `wandb sync <dir>` uploads later.
backends: [csv, wandb]
wandb:
  project: flowrl
  offline: true
