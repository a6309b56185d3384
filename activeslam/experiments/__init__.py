"""The app: config -> objects -> run -> one result row, and sweeps of runs.

:mod:`~activeslam.experiments.app` (``python -m activeslam``),
:mod:`~activeslam.experiments.registry` (the config groups and their options),
:mod:`~activeslam.experiments.sweep` (multiruns),
:mod:`~activeslam.experiments.markers` (the job marker ``job.json``) and
:mod:`~activeslam.experiments.collect` (one table from a sweep's job folders).
"""
