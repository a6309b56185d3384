# @package _global_
# Paper Fig. 1 (red): single robot, w_trace = 1e5.
# Run: python -m activeslam experiment=fig1_trace
defaults:
  - override /scenario: single_robot
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 1.0e5
