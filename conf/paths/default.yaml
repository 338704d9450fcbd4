# Everything steerlab writes goes under root_dir/outputs (git-ignored).
root_dir: ${steerlab_root:}   # $STEERLAB_ROOT, else the current directory
outputs_dir: ${steerlab_path:${paths.root_dir}}/outputs   # ~ expanded, made absolute
data_dir: ${paths.outputs_dir}/data          # generated simulator data
cache_dir: ${paths.outputs_dir}/cache        # decoded, cropped, resized frame caches
output_dir: ${hydra:runtime.output_dir}      # this run's folder (checkpoints, predictions, plots)
mlflow_uri: ${oc.env:MLFLOW_TRACKING_URI,sqlite:///${paths.outputs_dir}/mlflow.db}
mlflow_artifacts: ${paths.outputs_dir}/mlartifacts
