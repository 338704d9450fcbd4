# One GPU with mixed precision. Raise data.batch_size and data.num_workers on a GPU machine.
defaults:
  - default
accelerator: gpu
devices: 1
precision: auto   # bf16-mixed on Ampere and later, else 16-mixed (steerlab/training/compute.py)
