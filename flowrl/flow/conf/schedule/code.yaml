# The authors' TinyFlowNet schedule: lr 1e-4, halved at 200k steps and every 100k after, 600k steps.
steps: 600000
lr: 1.0e-4
first_halving: 200000
halving_every: 100000
