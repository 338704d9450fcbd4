# @package _global_
# budget=decisive: tables whose rows can be told apart. 5 seeds; on the simulator 100 training
# and 200 test sequences and the learning rate halved after every epoch
# (budget_data/decisive_sim.yaml). Chosen by measuring what each source of noise does to the
# seed spread (docs/results.md, "The budget"). All three tables: 50 runs (rows they share are
# trained once: reuse=true).
trainer:
  max_epochs: 6
model:
  scheduler:
    warmup_steps: 100   # optimiser steps
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
