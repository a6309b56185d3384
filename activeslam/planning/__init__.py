"""The planning problem an optimizer sees: costs of rolled-out plans and their evaluation.

:mod:`~activeslam.planning.costs` (the paper's cost, section VI-A: goal error + ``w_trace
trace(Sigma_T)`` + control, and its alternatives), :mod:`~activeslam.planning.problem` (plans ->
cost terms, with bounds and budget), :mod:`~activeslam.planning.symbolic` (the CasADi graph of
the smoothed rollout) and :mod:`~activeslam.planning.evaluation` (Monte Carlo executions of the
best plan).
"""
