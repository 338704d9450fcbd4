# steerlab training job: python -m steerlab.train [group=option ...] [key=value ...]
# Angles are in degrees unless a key's name or comment says otherwise.
defaults:
  - _self_               # first: the groups below (experiment, debug last) override this file
  - dataset: sim
  - fusion: none
  - camera: canonical    # canonical: every frame warped into one pinhole | native: crop + resize (the paper)
  - loss: steeringloss2
  - model: pilotnet_lstm
  - trainer: cpu
  - logger: mlflow
  - callbacks: default
  - paths: default
  - closed_loop: default   # closed_loop.enabled=true drives the model after testing it
  - variant: baseline      # a step of the drive ablation (conf/variant/, experiment=drive_ablation)
  - hydra: default
  - optional experiment: null
  - optional budget: null          # smoke | standard | paper: data size and epochs
  - optional budget_data@_global_: ${budget}_${dataset}  # e.g. budget_data/standard_sim.yaml
  - optional hparams_search: null  # an Optuna search: -m hparams_search=sim_optuna (after budget, before debug)
  - optional debug: null
  - optional debug_data@_global_: ${debug}_${dataset}   # e.g. debug_data/smoke_sim.yaml

task_name: train
seed: 0
# which run name MLflow shows; resolved in code as <dataset>-<loss>-<fusion>-s<seed>
run_name: null
tags: {}

data:
  seq_len: 16            # frames per training clip (loss at every step)
  clip_stride: null      # frames between clip starts; null = seq_len
  clip_jitter: true      # move clip starts randomly each draw
  batch_size: 4          # clips per batch (x seq_len frames)
  num_workers: 0         # loader processes; 0 = in the training process (fastest on few CPU cores: benchmarks/README.md, figure 3)
  height: 66             # network input, pixels
  width: 200
  interpolation: area    # area | linear (cv2.resize)
  eval_context: 16       # LSTM context (frames) of each evaluation prediction; null = stateful
  eval_chunk: 2048       # longest piece of a sequence evaluated at once (frames)
  augment:               # training clips only (off by default: on the simulator neither helped)
    flip_prob: 0.0       # mirror a clip left-right (steering negated, maps mirrored)
    brightness: 0.0      # scale a clip's pixels by a factor in [1 - b, 1 + b]
  sampling:              # how training clips are drawn (docs/model-and-training.md#balanced-sampling)
    balanced: false      # draw training clips weighted by their steering magnitude (with replacement)
    bin_deg: 5.0         # width of the |steering| bins (degrees) whose shares are evened out
    power: 1.0           # clip weight = (1 / its bin's share) ** power: 0 = uniform, 1 = each bin drawn equally often

# how the run uses the hardware (trainer.precision: auto picks the numeric precision;
# steerlab/training/compute.py, benchmarks/README.md)
compute:
  channels_last: true    # NHWC convolutions: faster on CPU (oneDNN) and GPU, same numbers up to rounding
  threads: null          # torch intra-op threads; null = torch's default (one per core)
  keep_freed_memory: true  # glibc keeps freed memory for the next step instead of unmapping it: no page-fault churn (steerlab/training/compute.py)

# continue a killed or failed run from its last finished epoch (checkpoints/last.ckpt): true =
# the newest unfinished run of this same configuration under paths.outputs_dir; or PATH = its
# run folder (or a checkpoint in it). steerlab/runs/resume.py
resume: false

# true: a job whose results fingerprint (steerlab/runs/fingerprints.py) a FINISHED run in the MLflow
# store already has is not trained again (the paper-table experiments set it: Table 2's RGB
# row is Table 1's SteeringLoss2 row); the report finds that run by the same fingerprint
reuse: false

# checkpoints (conf/callbacks/default.yaml): checkpoints/last.ckpt = the last finished epoch
# (resume continues from it), checkpoints/best.ckpt = the best val/acc@5 epoch.
# test: after training, validate and test the best checkpoint (best.ckpt); its predictions,
# metrics and closed-loop drive are the run's results (MLflow tag best_checkpoint)
test: true
# the metric returned to sweepers (hydra optimisers maximise/minimise it)
optimized_metric: val/acc@5
# log the tested network as an MLflow model of the run (a pyfunc: frames as the network sees
# them in, degrees out; steerlab/inference/pyfunc.py), linked to its test metrics
log_model: true
# a registered model NAME: the logged model becomes its next version (models:/NAME/<version>,
# mlflow models serve -m models:/NAME/1); null: not registered. Needs log_model=true
register_as: null
