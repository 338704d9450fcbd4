# SLURM cluster: one array task per sweep job, through hydra-submitit-launcher
# (pip install -e ".[sweep]"). Pick it with hydra/launcher=slurm and train on the GPU:
#   python -m steerlab.train -m hydra/launcher=slurm trainer=gpu data.num_workers=8 \
#     hydra.launcher.partition=gpu experiment=table1
# Every field of submitit_slurm (account, qos, constraint, setup, additional_parameters, ...)
# can be set the same way. The jobs share outputs/ and the MLflow store, so root_dir must lie
# on a file system that every node sees; SQLite's file locking is unreliable over NFS, so for
# many concurrent jobs point MLFLOW_TRACKING_URI at an MLflow server instead.
defaults:
  - submitit_slurm

timeout_min: 720         # wall-clock limit per job (minutes); budget=paper runs need the most
nodes: 1
tasks_per_node: 1        # one training process per job (trainer=gpu: one GPU)
gpus_per_node: 1
cpus_per_task: 10        # data.num_workers loader processes + the trainer
mem_gb: 32               # per node
partition: null          # null: the cluster's default partition; e.g. gpu
array_parallelism: 64    # most jobs of the sweep running at once
max_num_timeout: 0       # no automatic resubmission: a timed-out job does not resume
