# @package _global_
# Paper Fig. 1 (blue): single robot, w_trace = 0.
# Run: python -m activeslam experiment=fig1_no_trace
defaults:
  - override /scenario: single_robot
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 0
