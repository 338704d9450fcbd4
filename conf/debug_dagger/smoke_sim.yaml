# @package _global_
# debug=smoke for python -m steerlab.dagger (dagger.yaml picks this file by the debug and dataset choices):
# one DAgger iteration on one short road per scenario, about two minutes in all.
dagger:
  iterations: 1
  scenarios: [rural, obstacles]
  roads: 1
  distance_m: 120.0
  min_frames: 8
closed_loop:
  episodes: 1            # dagger.yaml's 8 roads per scenario would take minutes
