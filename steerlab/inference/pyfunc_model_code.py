"""The code MLflow runs to load a steerlab pyfunc model (MLflow's "models from code": the
model is this file plus its checkpoint artifact, not a pickled object, so loading it runs only
this code and ``torch.load(weights_only=True)``). Logged by ``steerlab.training.logged_model``;
the model itself is ``steerlab.inference.pyfunc.SteeringPythonModel``."""

from mlflow.models import set_model

from steerlab.inference.pyfunc import SteeringPythonModel

set_model(SteeringPythonModel())
