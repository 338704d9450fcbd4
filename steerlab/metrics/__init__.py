"""The steering metrics (torchmetrics, degrees in), below both training and evaluation:
``steering``."""
