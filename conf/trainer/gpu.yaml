# One GPU with mixed precision. Raise data.batch_size and data.num_workers on a GPU machine.
defaults:
  - default
accelerator: gpu
devices: 1
precision: 16-mixed
