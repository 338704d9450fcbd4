"""Imitation learning beyond behaviour cloning: DAgger (``loop``: the iterations, MLflow,
resumption; ``collect``: driving the model and recording expert labels; ``state``: the run
folder and its state file). ``python -m steerlab.dagger`` is the command."""
