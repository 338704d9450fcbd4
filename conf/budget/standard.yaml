# @package _global_
# budget=standard: a 3-seed table on 2 CPU cores in about 15 minutes on the simulator
# (docs/experiments.md, "Budgets"). With dataset=sim a smaller data set
# (budget_data/standard_sim.yaml); on a real
# data set only the epochs and the warm-up change.
trainer:
  max_epochs: 6
model:
  scheduler:
    warmup_steps: 100   # optimiser steps (6 epochs of the smaller data set are ~300 steps)
