"""The lowest layer of the project: shared types, input validation and small numerics.

Everything above imports from here and nothing here imports from above (numpy only), so the
layers stay acyclic (``docs/layout.md``)::

    core  <-  estimators, model  <-  rollout  <-  planning  <-  optimizers  <-  experiments
    core  <-  reporting  <-  experiments

:mod:`~activeslam.core.types` (``Belief``, ``Measurements``, ``CostTerms``),
:mod:`~activeslam.core.validation` and :mod:`~activeslam.core.params` (input checks),
:mod:`~activeslam.core.linalg` (``psd_sqrt``, ``wrap_angle``, ``sym``),
:mod:`~activeslam.core.arrays` (the numpy / torch array namespace) and
:mod:`~activeslam.core.ops` (the model's ops namespace on CasADi).
"""
