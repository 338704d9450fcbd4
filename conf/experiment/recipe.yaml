# @package _global_
# The recipe: one model measured open and closed loop; -m: Table 2 on it (RGB vs maps, 5 seeds).
# 400 mixed-world training sequences of 80 frames + one viewpoint copy each (64,000 frames),
# uniform clips (no balanced sampling), SteeringLoss2, orientation maps at the input, 5 epochs;
# tested on 80 sequences and driven on 32 held-out roads of 500 m per world (16 km per world;
# closed_loop.seed=1, never tuned on). Measured: docs/closed-loop.md ("Simulator version 4")
# and docs/results.md ("Table 2 on the recipe").
#   python -m steerlab.train experiment=recipe              # one model (maps at the input)
#   python -m steerlab.train -m experiment=recipe           # Table 2 on it: RGB vs maps, 5 seeds
#   python -m steerlab.report experiment=recipe
defaults:
  - override /loss: steeringloss2
  - override /fusion: input
  - override /camera: native    # measured so (docs/closed-loop.md); experiment=camera sweeps it
task_name: recipe
reuse: true                # a seed another sweep already trained (same config) is not trained again
dataset:
  sim:
    scenario: mixed
    n_train: 400
    n_val: 40
    n_test: 80
    viewpoint_copies: 1
trainer:
  max_epochs: 5
closed_loop:
  enabled: true
  episodes: 32             # roads of 500 m per world
  seed: 1
  workers: 2               # processes driving the roads (the report is the same for any number)
  video: null
hydra:
  sweeper:
    params:
      fusion: none,input
      seed: 0,1,2,3,4
