# @package _global_
# Paper Figs. 5 and 7: no landmarks, trace in the cost.
# Run: python -m activeslam experiment=fig5_7_no_landmarks_trace
defaults:
  - override /scenario: two_robot_no_landmarks
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 1.0e5
