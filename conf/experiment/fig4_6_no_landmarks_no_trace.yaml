# @package _global_
# Paper Figs. 4 and 6: no landmarks, trace not in the cost.
# Run: python -m activeslam experiment=fig4_6_no_landmarks_no_trace
defaults:
  - override /scenario: two_robot_no_landmarks
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  # Written by studies/paper/weights.py (the rule is in its docstring; D_REF = 0.5 m,
  # trace_init = trace(Sigma_T) of the initial mean plan = 0.03914,
  # T = 50 s). Rerun it after a change of layout or physics.
  w_trace: 0   # the paper's w = 0 comparison
  control_weight: 0.633   # 2 D_REF^2 T / (2 pi)^2: one full turn over T = D_REF^2
