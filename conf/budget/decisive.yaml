# @package _global_
# budget=decisive: tables whose rows can be told apart. 5 seeds; on the simulator 100 training
# and 200 test sequences, the learning rate halved every epoch and an exponential moving average
# of the weights (budget_data/decisive_sim.yaml); chosen by measuring the seed spread of each
# noise source (docs/results.md, "The budget"). All three tables: about 50 runs.
trainer:
  max_epochs: 6
model:
  scheduler:
    warmup_steps: 100   # optimiser steps
callbacks:
  weight_averaging:
    decay: 0.995        # per optimiser step: about the last 200 steps (1.6 epochs on the simulator)
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
