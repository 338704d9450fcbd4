# DAgger: python -m steerlab.dagger [group=option ...] [dagger.<key>=...] [output=json]
# Iteration 0 trains on the simulator's expert data; each later iteration drives the current
# model (a beta-mixture with the expert) on fresh roads, records the visited frames with the
# expert's labels, adds them to the training data and trains again (docs/closed-loop.md, "DAgger").
# The same dataset/fusion/loss/model/trainer groups as python -m steerlab.train.
defaults:
  - train
  - _self_
  - optional debug_dagger@_global_: ${debug}_${dataset}   # debug=smoke: debug_dagger/smoke_sim.yaml
  - override camera: native          # measured so (docs/closed-loop.md); camera=canonical to warp
  - override variant: orientations   # the recipe: 400 mixed-world sequences + viewpoint copies, balanced clips, orientation maps

# task_name (the MLflow experiment): dagger, or the chosen experiment's (experiment=NAME)
output: text           # text | json (exactly one JSON object on stdout; the rest goes to stderr)
# continue a killed DAgger run from its last complete iteration: true = the newest unfinished
# DAgger run of this configuration under paths.outputs_dir/dagger; or PATH = its folder
resume: false

dagger:
  iterations: 3          # DAgger iterations after iteration 0 (expert data only)
  beta_decay: 0.5        # expert share of the driving in iteration i: beta_decay ** i (0..1)
  init: finetune         # scratch | finetune: each iteration trains from a fresh network or the previous one's weights
  scenarios: [rural, highway, urban, obstacles]   # where the model is driven to collect data (steerlab/sim/scenario.py)
  roads: 4               # fresh roads per scenario and iteration
  distance_m: 500.0      # metres driven per road
  seed: 0                # DAgger's roads derive from this (never a training or evaluation road)
  min_frames: 16         # pieces of a drive between interventions shorter than this are dropped (frames)
  epochs: 1              # training epochs of iterations 1.. (null = trainer.max_epochs; with init=finetune fewer suffice)
  start: null            # a finished training run folder (trained with closed_loop.enabled) to take as iteration 0

closed_loop:
  enabled: true          # every iteration is driven on the held-out evaluation roads
  episodes: 8            # 8 roads of 500 m per scenario

hydra:
  run:
    dir: ${paths.outputs_dir}/dagger/${now:%Y-%m-%d_%H-%M-%S}
  # log lines go to stderr, so that stdout holds only the result (output=json: one JSON object)
  job_logging:
    handlers:
      console:
        stream: ext://sys.stderr
  hydra_logging:
    handlers:
      console:
        stream: ext://sys.stderr
