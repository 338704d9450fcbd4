# Experiment report:
#   python -m steerlab.report experiment=table1 [budget=NAME] [dataset=NAME|A,B]
#                             [tracking_uri=URI] [out=DIR] [partial=true] [summary_run=false]
#                             [reference=ROW] [output=text|json] [seeds='[0,1,...]']
# Reads the training runs of an experiment (conf/experiment/<name>.yaml) from MLflow and writes
# the paper's table (accuracy at 5 deg, SD) and an extended table as Markdown, LaTeX and CSV,
# for experiments whose runs drove in closed loop (closed_loop, camera_shift) also the
# closed-loop table (open-loop accuracy beside autonomy, interventions/km, lateral offset, ...),
# the figures (PNG) and one self-contained HTML page to `out`, prints the paper table (and the
# closed-loop table), and logs everything to a summary run named `report` in the same MLflow
# experiment (replacing the previous summary run of the same selection). Missing, failed or
# unfinished runs are listed and their cells say so; a bad option, an unknown experiment or an
# experiment without training runs exits 2 with one `steerlab: error:` line.
#
# The report composes from this folder of its own, not from conf/: there `experiment`, `budget`
# and `dataset` are the training command's config groups, here they are plain options. The
# experiments themselves are still read from conf/experiment/ (steerlab.reporting.grid).
defaults:
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

experiment: ???      # table1 | table2 | table3 | closed_loop | camera | camera_shift | camera_shift_wide | drive_ablation | recipe
budget: null         # the runs' budget tag (smoke | standard | paper | - for none); null = the
                     # only budget present (several present: an error listing them)
dataset: null        # one data set name or several, e.g. livi,pandora; null = all present
tracking_uri: ${paths.mlflow_uri}     # MLFLOW_TRACKING_URI, else outputs/mlflow.db
out: ${paths.outputs_dir}/reports/${experiment}   # relative = to the current directory
partial: false       # true: incomplete cells show the mean over the finished seeds (flagged)
summary_run: true    # log the outputs to the MLflow summary run `report`
reference: null      # the row every other row is compared with (paired by seed); null = the
                     # grid's first row (table1: mae, table2: none, table3: input)
seeds: null          # the seeds every row should have, e.g. seeds='[0,1,2,3,4,5,6,7,8,9]' (runs
                     # trained with seed=0,1,...,9 on the command line); null = the experiment's
                     # (and its budget's) seeds
output: text         # text: the tables | json: one JSON object (the rows, their seeds and the
                     # comparison with the reference row; docs/reviewing-results.md)

# where the outputs and the MLflow store are: the keys of conf/paths/default.yaml the report uses
paths:
  root_dir: ${steerlab_root:}   # $STEERLAB_ROOT, else the current directory
  outputs_dir: ${steerlab_path:${paths.root_dir}}/outputs
  mlflow_uri: ${oc.env:MLFLOW_TRACKING_URI,sqlite:///${paths.outputs_dir}/mlflow.db}

hydra:
  run:
    dir: .           # Hydra writes nothing here (no logs, no .hydra/); `out` is made by the report
  output_subdir: null
  job:
    chdir: false
