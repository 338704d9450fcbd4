"""The private parts of Hydra, OmegaConf, Lightning and MLflow that steerlab relies on, in one
module (``steerlab.compat.internals``), each with a test against the pinned versions
(``tests/test_compat.py``): an upgrade that moves one fails there first, and nowhere else."""
