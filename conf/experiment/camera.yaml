# @package _global_
# The camera table: the paper's input (each camera's own frames, RGB or RGB + orientation maps)
# against its rival, every frame warped into one canonical camera (camera=canonical, RGB or RGB +
# the canonical camera's maps), on the recipe's data and budget (conf/experiment/recipe.yaml),
# tested on 80 sequences and driven 16 km per world; 4 rows x 5 seeds. Then each run through
# camera_shift's held-out camera (outside the training cameras): its test split rendered again
# and 16 of its roads per world driven through it (the report's held-out camera table).
#   python -m steerlab.train -m experiment=camera
#   python -m steerlab.heldout "run='outputs/multiruns/<the sweep's folder>/*'"
#   python -m steerlab.report experiment=camera
defaults:
  - recipe
  - _self_
task_name: camera
hydra:
  sweeper:
    params:
      camera: native,canonical
      fusion: none,input
      seed: 0,1,2,3,4
