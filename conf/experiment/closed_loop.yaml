# @package _global_
# Closed loop: RGB vs RGB + orientations (input, conv4), SteeringLoss2 and MAE, driven after training.
# conv4 is the best conv-k of Table 3 on the simulator. Trained on the mixed simulator world
# (obstacles, lane changes, intersections, weather), then driven on held-out roads.
#   python -m steerlab.train -m experiment=closed_loop [budget=smoke|standard|paper]
#   python -m steerlab.report experiment=closed_loop
defaults:
  - override /camera: native    # measured so (docs/closed-loop.md)
task_name: closed_loop
dataset:
  sim:
    scenario: mixed
    frames_per_sequence: 120   # 12 s per sequence: more of each road (and obstacle) per sequence
closed_loop:
  enabled: true
hydra:
  sweeper:
    params:
      fusion: none,input,conv4
      loss: steeringloss2,mae
      seed: 0,1,2
