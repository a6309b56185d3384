# @package _global_
# Paper Fig. 11: two robots around an obstacle.
# Run: python -m activeslam experiment=fig11_obstacle
defaults:
  - override /scenario: two_robot_obstacle
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  # Written by studies/paper/weights.py (the rule is in its docstring; D_REF = 0.5 m,
  # trace_init = trace(Sigma_T) of the initial mean plan = 0.004939,
  # T = 75 s). Rerun it after a change of layout or physics.
  w_trace: 50.6   # D_REF^2 / trace_init = 0.25 / 0.004939
  control_weight: 0.95   # 2 D_REF^2 T / (2 pi)^2: one full turn over T = D_REF^2
