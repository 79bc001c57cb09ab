# @package _global_
# The CPU preset flowrl's shipped TinyFlowNets were trained with: the code's schedule shrunk 300x for a 2-core CPU
# (same shape: lr 1e-4 for the first third, then halved every sixth), bf16 autocast where the CPU has native bf16 units, and the balanced loss (static
# and moving pixels weighted equally; the authors' plain mean sits at the zero-flow plateau for thousands of steps
# because ~0.1% of the pixels move, see flowrl.flow.losses.flow_loss).
schedule:
  steps: 2000
  lr: 1.0e-4
  first_halving: 667
  halving_every: 333
loss_weighting: balanced
precision: auto   # bf16 where the CPU has native bf16 units (where the shipped nets were trained), else float32
