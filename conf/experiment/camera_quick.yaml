# @package _global_
# The camera table at the quick start's scale (the README's first command: the default data,
# budget and loss), for a CPU in about an hour: the paper's input (each camera's own frames, RGB
# or RGB + orientation maps) against every frame warped into one canonical camera; 4 rows x 3
# seeds. The recipe-scale table is experiment=camera.
#   python -m steerlab.train -m experiment=camera_quick
#   python -m steerlab.report experiment=camera_quick
task_name: camera_quick
reuse: true   # the quick start's own runs (python -m steerlab.train seed=S) are its RGB rows
hydra:
  sweeper:
    params:
      fusion: none,input
      camera: native,canonical
      seed: 0,1,2
