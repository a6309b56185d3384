# Replan the rest of the horizon from the filter's belief while executing
# (activeslam/planning/closed_loop.py). python -m activeslam execution=closed_loop
mode: closed_loop
replan_every_s: 10.0     # s between replans (a whole number of scenario.dt steps)
replan_rollouts: 150     # rollouts per replan; the initial plan uses the run's budget
