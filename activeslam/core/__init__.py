"""The lowest layer of the project: shared types, input validation and small numerics.

Everything above imports from here and nothing here imports from above (numpy only), so the
layers stay acyclic (``docs/layout.md``)::

    activeslam.core  <-  estimators  <-  activeslam (model, costs, problem)  <-  activeslam.experiments.app
    activeslam.core  <-  optimizers  <-  activeslam.experiments.app
"""
