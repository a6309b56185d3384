"""activeslam: multi-robot active SLAM planning with pluggable estimators, costs and optimizers.

Data flows one way: config -> :mod:`~activeslam.model.scenario` ->
:mod:`~activeslam.model.system` + :mod:`~activeslam.model.controls` ->
:mod:`~activeslam.rollout.simulate` with an :mod:`activeslam.estimators` filter ->
:mod:`~activeslam.planning.costs` -> :mod:`~activeslam.planning.problem` ->
:mod:`activeslam.optimizers` -> :mod:`~activeslam.planning.evaluation` ->
:mod:`~activeslam.reporting.results` row + :mod:`~activeslam.reporting.plotting`. The layers and
what each may import: ``docs/layout.md``.
"""

__version__ = "0.1.0"
