"""Result tables, reports and figures: reads what the runs wrote, needs nothing of the planner.

:mod:`~activeslam.reporting.results` (the result row's columns and files, ``docs/results.md``),
:mod:`~activeslam.reporting.report` (a sweep's ablation report, ``docs/report.md``) and
:mod:`~activeslam.reporting.plotting` (a run's figures).
"""
