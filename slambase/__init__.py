"""The lowest layer of the project: shared types, input validation and small numerics.

Everything above imports from here and nothing here imports from above (numpy only), so the
layers stay acyclic (``docs/layout.md``)::

    slambase  <-  estimators  <-  activeslam (model, costs, problem)  <-  activeslam.app
    slambase  <-  optimizers  <-  activeslam.app
"""
