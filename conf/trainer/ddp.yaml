# Distributed data parallel over all visible devices (GPUs; gloo on CPU when accelerator=cpu).
defaults:
  - default
accelerator: auto
devices: auto
strategy: ddp
sync_batchnorm: true
use_distributed_sampler: true
