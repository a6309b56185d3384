# @package _global_
# Paper Fig. 1 (red), second layout (conf/scenario/single_robot_left.yaml): single robot, trace in the cost (the paper's w_Sigma = 1e5 on its own noise
# levels; here the weight rule of studies/paper/weights.py, see the cost block).
# Run: python -m activeslam experiment=fig1_left_trace
defaults:
  - override /scenario: single_robot_left
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  # Written by studies/paper/weights.py (the rule is in its docstring; D_REF = 0.5 m,
  # trace_init = trace(Sigma_T) of the initial mean plan = 0.005037,
  # T = 50 s). Rerun it after a change of layout or physics.
  w_trace: 49.6   # D_REF^2 / trace_init = 0.25 / 0.005037
  control_weight: 0.633   # 2 D_REF^2 T / (2 pi)^2: one full turn over T = D_REF^2
