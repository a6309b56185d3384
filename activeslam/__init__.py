"""activeslam: multi-robot active SLAM planning with pluggable estimators, costs and optimizers.

Data flows one way: config -> :mod:`~activeslam.model.scenario` -> :mod:`~activeslam.model.system` +
:mod:`~activeslam.model.controls` -> :mod:`~activeslam.rollout.simulate` with an ``estimators`` filter ->
:mod:`~activeslam.planning.costs` -> :mod:`~activeslam.planning.problem` -> ``optimizers`` ->
:mod:`~activeslam.planning.evaluation` -> :mod:`~activeslam.reporting.results` row + :mod:`~activeslam.reporting.plotting`.
"""

__version__ = "0.1.0"
