# @package _global_
# The paper's Table 1: RGB input, the four losses (3 seeds; budget=decisive: 5).
#   python -m steerlab.train -m experiment=table1 [budget=smoke|standard|paper] [dataset=...]
#   python -m steerlab.report experiment=table1
defaults:
  - override /fusion: none
  - override /camera: native    # the paper's input: each camera's own frames
task_name: table1          # the MLflow experiment the runs go to
reuse: true                # a row another table already trained (same config) is not trained again
hydra:
  sweeper:
    params:
      loss: mae,mse,steeringloss,steeringloss2
      seed: 0,1,2
