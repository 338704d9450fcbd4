# @package _global_
# The paper's Table 2: SteeringLoss2, RGB vs RGB + orientation maps at the input (3 seeds; budget=decisive: 5).
#   python -m steerlab.train -m experiment=table2 ; python -m steerlab.report experiment=table2
defaults:
  - override /loss: steeringloss2
  - override /camera: native    # the paper's input: each camera's own frames
task_name: table2
reuse: true                # a row another table already trained (same config) is not trained again
hydra:
  sweeper:
    params:
      fusion: none,input
      seed: 0,1,2
