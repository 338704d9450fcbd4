# @package _global_
# Models that drive: baseline, + more data, + viewpoint augmentation, + balanced sampling, + orientation maps, + DAgger.
# Each variant (conf/variant/) adds one change to the one before; 3 seeds each, every model driven
# on 8 held-out roads per scenario after testing. The DAgger rows are python -m steerlab.dagger
# runs of the last variant (its iterations 1..dagger.iterations of conf/dagger.yaml).
#   python -m steerlab.train -m experiment=drive_ablation
#   python -m steerlab.dagger experiment=drive_ablation variant=orientations seed=S  # S = 0, 1, 2
#   python -m steerlab.report experiment=drive_ablation
# Leave budget= out: a budget sets the data size and epochs, which are what the variants change.
defaults:
  - override /camera: native    # measured so (docs/closed-loop.md)
task_name: drive_ablation
closed_loop:
  enabled: true
  episodes: 8
  scenarios: [rural, highway, urban, obstacles]
  video: null
hydra:
  sweeper:
    params:
      variant: baseline,more_data,viewpoint,balanced,orientations
      seed: 0,1,2
