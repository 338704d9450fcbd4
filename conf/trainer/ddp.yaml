# Distributed data parallel over all visible devices (GPUs; gloo on CPU when accelerator=cpu).
defaults:
  - default
accelerator: auto
devices: auto
num_nodes: 1               # machines; on SLURM one task per device (docs/scaling-out.md)
strategy: ddp
sync_batchnorm: true
use_distributed_sampler: true
