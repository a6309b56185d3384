# @package _global_
# Paper Figs. 4 and 6: no landmarks, trace not in the cost.
# Run: python -m activeslam experiment=fig4_6_no_landmarks_no_trace
defaults:
  - override /scenario: two_robot_no_landmarks
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 0
