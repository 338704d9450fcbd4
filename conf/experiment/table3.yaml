# @package _global_
# The paper's Table 3: SteeringLoss2, orientation maps concatenated at the input or after conv1..5.
#   python -m steerlab.train -m experiment=table3 ; python -m steerlab.report experiment=table3
defaults:
  - override /loss: steeringloss2
  - override /camera: native    # the paper's input: each camera's own frames
task_name: table3
reuse: true                # a row another table already trained (same config) is not trained again
hydra:
  sweeper:
    params:
      fusion: input,conv1,conv2,conv3,conv4,conv5
      seed: 0,1,2
