# MLflow run in the SQLite store (MLFLOW_TRACKING_URI overrides paths.mlflow_uri).
mlflow:
  _target_: steerlab.runs.tracking.SteerlabMLFlowLogger
  experiment_name: ${task_name}
  tracking_uri: ${paths.mlflow_uri}
  artifact_location: ${paths.mlflow_artifacts}
  run_name: null          # set from run_name in code
  tags: ${tags}
  log_model: false
