# @package _global_
# Paper Figs. 9-10: through landmarks, trace in the cost.
# Run: python -m activeslam experiment=fig9_10_landmarks_trace
defaults:
  - override /scenario: two_robot_landmarks
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  # Written by studies/paper/weights.py (the rule is in its docstring; D_REF = 0.5 m,
  # trace_init = trace(Sigma_T) of the initial mean plan = 0.01572,
  # T = 75 s). Rerun it after a change of layout or physics.
  w_trace: 15.9   # D_REF^2 / trace_init = 0.25 / 0.01572
  control_weight: 0.95   # 2 D_REF^2 T / (2 pi)^2: one full turn over T = D_REF^2
