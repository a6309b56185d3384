"""Equal-budget tuning of the samplers' own hyperparameters (``run.py``, ``grids.yaml``)."""
