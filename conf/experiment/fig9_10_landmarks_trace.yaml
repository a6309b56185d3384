# @package _global_
# Paper Figs. 9-10: through landmarks, trace in the cost.
# Run: python -m activeslam experiment=fig9_10_landmarks_trace
defaults:
  - override /scenario: two_robot_landmarks
  - override /cost: terminal_trace
  - override /optimizer: cem

cost:
  w_trace: 1.0e5
