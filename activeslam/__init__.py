"""activeslam: multi-robot active SLAM planning with pluggable estimators, costs and optimizers.

Data flows one way: config -> :mod:`~activeslam.scenario` -> :mod:`~activeslam.system` +
:mod:`~activeslam.controls` -> :mod:`~activeslam.rollout` with an ``estimators`` filter ->
:mod:`~activeslam.costs` -> :mod:`~activeslam.problem` -> ``optimizers`` ->
:mod:`~activeslam.evaluation` -> :mod:`~activeslam.results` row + :mod:`~activeslam.plotting`.
"""

__version__ = "0.1.0"
